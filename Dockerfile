# The uavrelay image: every process of the system (router, world, ground station, recorder, agents),
# run as `python -m <module>` from /app. The Python packages come from build/wheelhouse, downloaded on
# the host by `make wheelhouse`; the build needs no network (`make image` builds with --network none).
#   make image                          # BASE = uavrelay-base:bookworm, built from a Debian rootfs: no registry
#   make image BASE=python:3.11-slim    # on a machine with a registry
#   docker build --build-arg BASE=python:3.11-slim -t uavrelay:latest .   # the same, after make wheelhouse
ARG BASE=python:3.11-slim

FROM ${BASE} AS venv
COPY build/wheelhouse /wheels
RUN python3 -m venv /opt/venv \
 && /opt/venv/bin/pip install --no-cache-dir --no-index --find-links /wheels \
      -r /wheels/requirements.txt -c /wheels/constraints.txt \
 && rm -rf /opt/venv/lib/python3*/site-packages/rerun_cli /opt/venv/bin/rerun
# (rerun_cli is the viewer, 280 MB: containers only write .rrd files; `uavrelay view` on the host opens them)

FROM ${BASE}
COPY --from=venv /opt/venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH PYTHONPATH=/app PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORKDIR /app
COPY splat splat
COPY uavrelay uavrelay
COPY agents agents
COPY ground_station ground_station
COPY world world
COPY scenarios scenarios
RUN python -m compileall -q splat uavrelay agents ground_station world
CMD ["python", "-m", "uavrelay.tools.router", "--listen", "tcp/0.0.0.0:7447"]

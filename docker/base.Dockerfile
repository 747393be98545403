# uavrelay-base:bookworm: Debian bookworm with python3 (3.11) and python3-venv, from the rootfs tarball
# that docker/rootfs.sh makes (build/base/rootfs.tar, the build context). Nothing is pulled.
FROM scratch
ADD rootfs.tar /
CMD ["/usr/bin/python3"]

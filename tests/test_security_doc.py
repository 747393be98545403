"""docs/security.md lists the access table and messages that uavrelay/acl.py generates (no drift)."""

from __future__ import annotations

from pathlib import Path

from uavrelay import acl
from uavrelay.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_the_security_doc_holds_the_generated_tables() -> None:
    doc = (ROOT / "docs" / "security.md").read_text()
    uavs = [u.id for u in load_scenario(ROOT / "scenarios" / "paper_scenario1.toml").uavs]
    table = acl.markdown_table("RUN", uavs)
    assert table in doc, f"docs/security.md: replace its access table with\n{table}"
    assert acl.markdown_messages() in doc, (
        f"docs/security.md: its messages table is\n{acl.markdown_messages()}"
    )


def test_the_acl_is_deny_by_default_with_one_subject_and_policy_per_role() -> None:
    cfg = acl.acl_config("r", [2, 1])
    assert cfg["enabled"] is True and cfg["default_permission"] == "deny"
    roles = ["world", "ground_station", "recorder", "launcher", "uav1", "uav2"]
    assert [s["usernames"] for s in cfg["subjects"]] == [[r] for r in roles]
    assert [p["subjects"] for p in cfg["policies"]] == [[r] for r in roles]
    rules = {r["id"]: r for r in cfg["rules"]}
    assert rules["uav2-ingress-put"]["key_exprs"] == ["uavrelay/v1/r/uav/2/state"]
    assert all(r["permission"] == "allow" and r["key_exprs"] for r in cfg["rules"])
    assert acl.acl_config("r", [1, 2]) == cfg  # a pure function of the run and the UAV ids

#!/usr/bin/env python3
"""Per-trajectory summary of a demonstration directory written by `elemental demos` (or a run's
demos/): length, return, reward per step, whether the episode met the task's success, and the
first / last / min / max of chosen observation entries.

    python3 scripts/demo_summary.py DIR [--obs INDEX[,INDEX...]]

Reads demos.json (the header) and the .npy arrays it names; the standard library only, so it
runs on a machine without numpy. Example (FrankaCabinet's drawer opening is observation 21):

    elemental demos --task franka_cabinet -n 8 -o /tmp/fr && python3 scripts/demo_summary.py /tmp/fr --obs 21
"""
import argparse
import array
import ast
import json
import os
import struct
import sys

_TYPES = {"<f4": "f", "<f8": "d", "<i4": "i", "<i8": "q", "|u1": "B", "<u1": "B", "|b1": "B"}


def load_npy(path):
    with open(path, "rb") as f:
        raw = f.read()
    if raw[:6] != b"\x93NUMPY":
        sys.exit(f"demo_summary: {path} is not a .npy file")
    major = raw[6]
    if major == 1:
        (hlen,), start = struct.unpack("<H", raw[8:10]), 10
    else:
        (hlen,), start = struct.unpack("<I", raw[8:12]), 12
    header = ast.literal_eval(raw[start:start + hlen].decode("latin1"))
    if header.get("fortran_order"):
        sys.exit(f"demo_summary: {path} is Fortran-ordered, which this reader does not handle")
    code = _TYPES.get(header["descr"])
    if code is None:
        sys.exit(f"demo_summary: {path} has dtype {header['descr']}, which this reader does not handle")
    data = array.array(code)
    data.frombytes(raw[start + hlen:])
    return data, tuple(header["shape"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir")
    ap.add_argument("--obs", default="", help="comma-separated observation indices to summarise")
    a = ap.parse_args()
    head_path = os.path.join(a.dir, "demos.json")
    if not os.path.exists(head_path):
        sys.exit(f"demo_summary: no demos.json in {a.dir}")
    with open(head_path) as f:
        head = json.load(f)
    obs, shape = load_npy(os.path.join(a.dir, "observations.npy"))
    rewards, _ = load_npy(os.path.join(a.dir, "rewards.npy"))
    lengths, _ = load_npy(os.path.join(a.dir, "episode_lengths.npy"))
    success = head.get("success", {})
    per_traj = success.get("per_trajectory", [])
    D = shape[1]
    idx = [int(x) for x in a.obs.split(",") if x.strip()]
    for i in idx:
        if not 0 <= i < D:
            sys.exit(f"demo_summary: --obs {i} is outside [0, {D - 1}]")
    names = {}
    for entry in head.get("observation_layout", []):
        for k in range(entry.get("begin", 0), entry.get("end", 0)):
            names[k] = entry.get("name", "")
    policy = head.get("policy", {})
    if not isinstance(policy, dict):
        policy = {"source": policy}
    sel = head.get("selection")
    kept = f", the most successful of {sel.get('rolled_out', '?')} episodes" if isinstance(sel, dict) else ""
    print(f"{head.get('task', '?')}: {len(lengths)} demonstrations of {policy.get('source', '?')} "
          f"(seed {head.get('seed', '?')}, {policy.get('actions', '?')} actions{kept})")
    off = 0
    for t, L in enumerate(lengths):
        ret = sum(rewards[off:off + L])
        line = f"  demo {t}: length {L}, return {ret:.1f} ({ret / max(L, 1):.2f}/step)"
        if t < len(per_traj):
            line += f", {success.get('name', 'success')} {per_traj[t]:g}"
        for i in idx:
            col = [obs[(off + s) * D + i] for s in range(L)]
            label = f"obs[{i}]" + (f" {names[i]}" if names.get(i) else "")
            line += f"; {label} first {col[0]:.3f} last {col[-1]:.3f} min {min(col):.3f} max {max(col):.3f}"
        print(line)
        off += L


if __name__ == "__main__":
    main()

"""Ship a policy: `python -m rl.learn.export SRC DEST [--note TEXT]`.

Writes the actor of the checkpoint SRC (an rl.learn.train, rl.learn.curriculum or rl.learn.imitate run) to DEST as
an actor-only file (`rl.learn.checkpoint.save_actor`: no critic, optimiser state or envs; a third of the
size; with `--critic` the critic's parameters too, a warm start for rl.learn.train --init), with SRC's
config and its meta plus `lineage`: SRC's path, update count and the note.
"""
from __future__ import annotations

import argparse

from rl.learn import checkpoint


def export(src: str, dest: str, note: str = "", critic: bool = False) -> dict:
    """Write the actor-only file (with the critic's parameters where `critic`); returns its meta."""
    ckpt = checkpoint.load(src)
    params = ckpt.state.get("actor", {}).get("params")
    if params is None:
        raise checkpoint.CheckpointError(f"checkpoint {src} holds no actor parameters")
    meta = {**ckpt.meta, "lineage": {"source": src, "update": ckpt.update, "note": note}}
    critic_params = ckpt.state.get("critic", {}).get("params") if critic else None
    if critic and critic_params is None:
        raise checkpoint.CheckpointError(f"checkpoint {src} holds no critic parameters")
    checkpoint.save_actor(dest, params, ckpt.config, ckpt.update, meta, critic_params)
    return meta


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m rl.learn.export", description=__doc__.split("\n")[0])
    p.add_argument("src", help="checkpoint to take the actor from")
    p.add_argument("dest", help="policy file to write (e.g. policies/5v5.msgpack)")
    p.add_argument("--note", default="", help="a line of lineage kept in the file's meta")
    p.add_argument("--critic", action="store_true",
                   help="keep the critic's parameters too (a warm start that rl.learn.train --init reads)")
    args = p.parse_args(argv)
    try:
        export(args.src, args.dest, args.note, args.critic)
    except checkpoint.CheckpointError as e:
        p.exit(2, f"{p.prog}: error: {e}\n")
    print(f"wrote {args.dest} ({'actor and critic' if args.critic else 'actor only'}) from {args.src}")


if __name__ == "__main__":
    main()

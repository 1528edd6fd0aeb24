"""Options and steps shared by subcommands: the hierarchy, the angle set."""

from __future__ import annotations

import argparse


def add_hierarchy(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("hierarchy", metavar="HIERARCHY",
                        help="joint hierarchy file (.json: fk's hierarchy format)")


def add_angles(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("angle sets")
    group.add_argument("-a", "--angles", metavar="FILE",
                       help="angle set: JSON (one pose or {\"frames\": [...]}), JSON Lines, "
                            "or wide CSV/TSV; '-' reads stdin. Without it: the rest pose")
    group.add_argument("--set", metavar="JOINT=V[,V...]", action="append", default=[],
                       help="set a joint's values in every frame, over the angle set (repeatable)")
    group.add_argument("--angle-unit", choices=("deg", "rad"), default=None,
                       help="unit of angles in files that do not state one, and of --set (default: deg)")
    group.add_argument("--clamp", action="store_true",
                       help="clamp values to the joints' limits instead of failing")


def load_scene(args):
    import fkcore

    return fkcore.load(args.hierarchy)


def load_poses(args, skeleton):
    """The Poses the angle options describe (the rest pose when none)."""
    from fkcore import poses

    if args.angles is not None:
        return poses.read_angles(args.angles, skeleton, angle_unit=args.angle_unit,
                                 sets=args.set, clamp=args.clamp)
    if args.set:
        return poses.sets_only(skeleton, args.set, angle_unit=args.angle_unit, clamp=args.clamp)
    return poses.rest(skeleton)


def comma_list(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]

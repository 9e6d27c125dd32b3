"""The input options of every subcommand that reads a sequence, and the one loader behind them.

``repho refine``, ``eval``, ``render``, ``batch`` and ``bag import`` call :func:`add_input_arguments`,
which adds one argument group ``input``: the input path(s), ``--object-dir``, ``--namespace`` and the
world-frame overrides ``--up X,Y,Z --floor H`` / ``--extrinsics FILE.json``
(:mod:`repho_ros.formats.world_override`). :meth:`InputOptions.from_args` reads them back and
:func:`load_input` reads a sequence with them:

* a project ``.npz``, a VisTracker pickle or a BEHAVE / InterCap sequence folder (or one of its two
  parameter files) through :func:`repho_ros.formats.load_any`: templates from ``--object-dir``, else an
  ``objects/`` folder beside the data, else the built-in ones; camera-frame files put into the world
  by the estimate, the overrides, or a known ``world_from_source``;
* one namespace of an MCAP bag (a crashed recording's ``.part`` up to its last complete chunk): the
  one named, else the first of the command's preferred namespaces that the bag holds, else its only one.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

from repho_ros.errors import InputError
from repho_ros.formats.world_override import WorldOverride, add_world_frame_arguments, override_from_args

KINEMATIC = "/repho/kinematic"
REFINED = "/repho/refined"
GROUND_TRUTH = "/repho/ground_truth"
BAG_SUFFIXES = (".mcap", ".mcap.part")
INPUT_HELP = "sequence: project .npz, VisTracker .pkl, BEHAVE/InterCap sequence folder, or MCAP bag"
_SAME = object()


def is_bag(path: str | os.PathLike) -> bool:
    """True for an MCAP bag or a crashed recording (``.mcap.part``)."""
    return str(path).endswith(BAG_SUFFIXES)


def choose_namespace(available: list[str], wanted: str | None, prefer: tuple[str, ...], source) -> str:
    """``wanted`` (it must be in ``available``), else the first of ``prefer`` there, else the only one."""
    if wanted:
        if wanted not in available:
            what = f"the bag has {', '.join(available)}" if available else "the bag holds no sequence"
            raise InputError(source, f"no sequence under {wanted}; {what}", "--namespace")
        return wanted
    for ns in prefer:
        if ns in available:
            return ns
    if len(available) == 1:
        return available[0]
    if not available:
        raise InputError(source, "the bag holds no sequence (no <namespace>/sequence_info topic)")
    raise InputError(source, f"several sequences ({', '.join(available)}); choose one with --namespace", "--namespace")


def load_input(
    path: str | os.PathLike,
    object_dir: str | os.PathLike | None = None,
    namespace: str | None = KINEMATIC,
    world: WorldOverride | None = None,
    *,
    prefer: tuple[str, ...] = (),
    world_from_source=None,
):
    """Read any supported sequence in the world frame (see the module doc).

    Args:
        path: the file or folder.
        object_dir: object templates in the BEHAVE layout (None: beside the data, else built in).
        namespace: the sequence of a bag (None: the first of ``prefer`` the bag holds, else its only one).
        world: user-given world frame of camera-frame files (ignored with a warning for project files).
        world_from_source: (4, 4) known world-from-camera transform of camera-frame files (replaces the
            estimate and ``world``).
    Raises:
        InputError: one line naming the file and the problem.
    """
    if is_bag(path):
        from msg_adapters.bagfile import bag_info, read_bag_sequence

        if not namespace:
            namespace = choose_namespace(bag_info(path)["sequences"], None, prefer, path)
        return read_bag_sequence(path, namespace)
    from repho_ros.formats import load_any

    return load_any(path, object_dir=object_dir, world_from_source=world_from_source, world_override=world)


@dataclass(frozen=True)
class InputOptions:
    """The parsed input options: ``--object-dir``, ``--namespace`` and the world-frame override."""

    object_dir: str | None = None
    namespace: str | None = KINEMATIC
    world: WorldOverride | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> InputOptions:
        return cls(
            getattr(args, "object_dir", None) or None, getattr(args, "namespace", KINEMATIC), override_from_args(args)
        )

    def load(self, path, namespace=_SAME, prefer: tuple[str, ...] = (), world_from_source=None):
        """:func:`load_input` of ``path`` with these options (``namespace`` replaces this one's)."""
        ns = self.namespace if namespace is _SAME else namespace
        return load_input(path, self.object_dir, ns, self.world, prefer=prefer, world_from_source=world_from_source)


def add_input_arguments(
    parser: argparse.ArgumentParser,
    inputs: list[tuple[tuple[str, ...], dict]] | None = None,
    namespace: str | None = KINEMATIC,
    namespace_help: str = "the sequence namespace of an MCAP input",
):
    """Add the group ``input`` to ``parser``: ``inputs`` (``[(flags, add_argument kwargs)]``; default one
    positional ``input``), ``--object-dir``, ``--namespace`` (default ``namespace``) and ``--up``,
    ``--floor``, ``--extrinsics``. Returns the group (a command adds its own input options to it)."""
    group = parser.add_argument_group(
        "input",
        "the world frame of camera-frame inputs (VisTracker, BEHAVE, InterCap) is estimated from the feet, "
        "body, object and camera roll unless --up/--floor or --extrinsics give it",
    )
    for flags, kwargs in inputs if inputs is not None else [(("input",), {"help": INPUT_HELP})]:
        group.add_argument(*flags, **kwargs)
    group.add_argument(
        "--object-dir",
        default=None,
        metavar="DIR",
        help="object templates in the BEHAVE layout (<name>/<name>_f1000.ply); default: an objects/ folder "
        "beside the data, else the built-in ones",
    )
    group.add_argument("--namespace", default=namespace, metavar="NS", help=namespace_help)
    add_world_frame_arguments(parser, group)
    return group

"""``repho synth``: write a synthetic ground-truth interaction and a noisy reconstruction of it.

``repho synth --kind KIND --seed N --out DIR [--format repho|vistracker|behave] [--noise-profile default|hard]
[--noise-config YAML]``
writes ``DIR/gt.npz`` and ``DIR/noisy.npz`` (project format), or with ``--format vistracker`` /
``behave`` the real formats in the sequence's camera frame under ``DIR/gt/`` and ``DIR/noisy/``
(pickle or npz files plus the object template), so loaders are exercised on real-format files.
``repho synth --list`` names the kinds, one a line: ``kind: description (objects)``, the short kinds first,
then the long ones (``repho_ros.synth.long_kinds``).

The noise YAML is a mapping of :class:`repho_ros.synth.NoiseConfig` fields (optionally under
``ros__parameters``, or ``/synth: {ros__parameters: {noise: {...}}}``); unknown keys are an error. Its
fields override those of the noise profile (``default``: the calibrated noise; ``hard``: the same with
the reconstruction failure events on, ``NoiseConfig.hard()``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from repho_ros.errors import InputError

FORMATS = ("repho", "vistracker", "behave")


def add_parser(sub) -> None:
    p = sub.add_parser("synth", help="generate a synthetic GT interaction and a noisy reconstruction of it")
    p.add_argument("--list", action="store_true", help="name the interaction kinds (with a description) and exit")
    p.add_argument("--kind", help="interaction kind (see --list)")
    p.add_argument("--seed", type=int, default=0, help="seed of the interaction (object, placement, timing)")
    p.add_argument("--noise-seed", type=int, default=None, help="seed of the noise (default: --seed)")
    p.add_argument("--out", help="output folder")
    p.add_argument("--format", choices=FORMATS, default="repho", help="file format (default: repho .npz)")
    p.add_argument(
        "--noise-profile",
        default="default",
        choices=("default", "hard"),
        help="noise profile: default (calibrated) or hard (plus reconstruction failure events)",
    )
    p.add_argument("--noise-config", default=None, help="YAML with NoiseConfig fields (override the profile's)")
    p.set_defaults(func=run)


def load_noise_config(path: str | None, profile: str = "default"):
    """:class:`NoiseConfig` of the named ``profile`` (``synth.noise.PROFILES``) with the fields a YAML file sets
    (flat, ``ros__parameters`` or ``/synth`` -> ``noise``) in place of the profile's."""
    import dataclasses

    from repho_ros.config import from_dict, read_yaml_mapping
    from repho_ros.synth import NoiseConfig
    from repho_ros.synth.noise import PROFILES

    if profile not in PROFILES:
        raise InputError("noise profile", f"unknown profile {profile!r}; known: {', '.join(PROFILES)}")
    base = PROFILES[profile]()
    if path is None:
        return base
    data = read_yaml_mapping(path)
    for key in ("/synth", "synth"):
        if isinstance(data.get(key), dict):
            data = data[key]
    data = data.get("ros__parameters", data)
    data = data.get("noise", data) if isinstance(data.get("noise"), dict) else data
    loaded = from_dict(NoiseConfig, data, str(path))
    return dataclasses.replace(base, **{k: getattr(loaded, k) for k in data})


def run(args) -> int:
    from repho_ros.synth import KIND_DESCRIPTIONS, KIND_OBJECTS, KINDS, apply_noise, generate
    from repho_ros.synth.long_kinds import LONG_DESCRIPTIONS, LONG_KINDS, LONG_OBJECTS

    if args.list:
        for kind in KINDS:
            print(f"{kind}: {KIND_DESCRIPTIONS[kind]} ({', '.join(KIND_OBJECTS[kind])})")
        for kind in LONG_KINDS:
            print(f"{kind}: {LONG_DESCRIPTIONS[kind]} ({', '.join(LONG_OBJECTS[kind])})")
        return 0
    if not args.kind:
        raise InputError("repho synth", "give --kind KIND (or --list)", "--kind")
    if args.kind not in KINDS + LONG_KINDS:
        raise InputError("repho synth", f"unknown kind {args.kind!r}; known: {', '.join(KINDS + LONG_KINDS)}", "--kind")
    if not args.out:
        raise InputError("repho synth", "give --out DIR", "--out")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(out, "exists and is not a folder", "--out")
    noise_cfg = load_noise_config(args.noise_config, args.noise_profile)
    gt = generate(args.kind, args.seed)
    noise_seed = args.seed if args.noise_seed is None else args.noise_seed
    noisy = apply_noise(gt, noise_cfg, np.random.default_rng([noise_seed, 20260]))
    cam = np.asarray(gt.meta["camera_from_world"], float)
    out.mkdir(parents=True, exist_ok=True)
    if args.format == "repho":
        from repho_ros.data.io_repho import save_sequence

        paths = [save_sequence(gt, out / "gt.npz"), save_sequence(noisy, out / "noisy.npz")]
    else:
        from repho_ros import formats

        write = formats.write_vistracker if args.format == "vistracker" else formats.write_behave
        paths = [write(gt, out / "gt", cam), write(noisy, out / "noisy", cam)]
    print(
        f"{args.kind} seed {args.seed}: {gt.obj.name} x{gt.obj.scale:.2f}, {gt.num_frames} frames "
        f"({gt.num_frames / gt.fps:.1f} s), {int((~noisy.valid).sum())} dropped in the noisy copy"
    )
    for label, path in zip(("gt", "noisy"), paths):
        print(f"  {label}: {path}")
    return 0

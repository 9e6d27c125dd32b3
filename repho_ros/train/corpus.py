"""The clips a pretrained tracking prior learns from (``repho pretrain``): synthetic ground truth and noisy
copies of every kind over many generator seeds, and optionally a user's folder of sequences.

Two generator-seed ranges never enter a corpus:

- :data:`SUITE_SEEDS` (0-99): the clips of the benchmark suite (``bench/table3.py`` uses seed 0 of each
  kind, the documented runs seeds up to 16) and the bundled bag (lift_box 0);
- :data:`HELDOUT_SEEDS` (1000-1099): the held-out clips of the prior's evaluation (``bench/prior.py``).

A clip is named ``<kind>_<seed>_<variant>`` (variant ``gt`` or ``noisy``; the noisy copy is
``apply_noise(generate(kind, seed), None, seed)``, the default noise as the suite's clips have it) or
``user:<name>`` for a sequence of the user's folder. :func:`corpus_manifest` writes the list with the
rules that made it, next to the checkpoint.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from repho_ros.errors import InputError

#: Generator seeds of the suite, the benches and the bundled bag: never in a corpus.
SUITE_SEEDS = range(0, 100)
#: Generator seeds of the prior's held-out evaluation: never in a corpus.
HELDOUT_SEEDS = range(1000, 1100)
VARIANTS = ("gt", "noisy")
USER_KIND = "user"


@dataclass(frozen=True)
class ClipSpec:
    """One clip of the corpus, rebuilt on demand (the generator is deterministic in its seed).

    Attributes:
        kind: a synthetic kind (``repho_ros.synth.KINDS``) or ``"user"``.
        seed: generator seed (synthetic clips; -1 for user files).
        variant: ``gt``, ``noisy`` or ``file``.
        path: the user file or folder (``file`` only).
        name: the user sequence's name (``file`` only).
        namespace: the sequence namespace of an MCAP user file, or None.
        unit_kind: the batch discovery's format tag of a user file (``repho_ros.batch.discover``).
    """

    kind: str
    seed: int = -1
    variant: str = "noisy"
    path: str = ""
    name: str = ""
    namespace: str | None = None
    unit_kind: str = ""

    @property
    def clip_id(self) -> str:
        return f"{USER_KIND}:{self.name}" if self.variant == "file" else f"{self.kind}_{self.seed}_{self.variant}"

    def load(self):
        """The clip's ``HOISequence`` (world frame); InputError naming the file for a bad user file."""
        if self.variant == "file":
            from repho_ros.batch.discover import SequenceInput, load_unit

            return load_unit(SequenceInput(self.name, self.path, self.unit_kind, namespace=self.namespace))
        from repho_ros.synth import apply_noise, generate

        gt = generate(self.kind, self.seed)
        if self.variant == "gt":
            return gt
        return apply_noise(gt, None, self.seed)


def reserved(seed: int) -> bool:
    """Whether generator seed ``seed`` belongs to the suite or the held-out clips."""
    return seed in SUITE_SEEDS or seed in HELDOUT_SEEDS


def corpus_seeds(first: int, count: int) -> list[int]:
    """``count`` generator seeds from ``first`` upwards, skipping :data:`SUITE_SEEDS` and :data:`HELDOUT_SEEDS`."""
    out, s = [], max(0, int(first))
    while len(out) < count:
        if not reserved(s):
            out.append(s)
        s += 1
    return out


def build_corpus(
    kinds: list[str] | tuple[str, ...],
    seeds_per_kind: int,
    first_seed: int = 100,
    variants: list[str] | tuple[str, ...] = VARIANTS,
    user_dirs: list[str] | tuple[str, ...] = (),
) -> list[ClipSpec]:
    """The corpus: for each kind (empty = all 12) ``seeds_per_kind`` generator seeds from ``first_seed``
    (:func:`corpus_seeds`), one clip per variant, then every sequence :func:`repho_ros.batch.discover` finds
    in ``user_dirs``. Raises InputError for an unknown kind or variant, an empty corpus, a bad folder."""
    from repho_ros.synth import KINDS

    kinds = list(kinds) or list(KINDS)
    unknown = sorted(set(kinds) - set(KINDS))
    if unknown:
        raise InputError("corpus", f"unknown kinds {unknown}; known: {list(KINDS)}", "kinds")
    bad = sorted(set(variants) - set(VARIANTS))
    if bad:
        raise InputError("corpus", f"unknown variants {bad}; known: {list(VARIANTS)}", "variants")
    clips = [
        ClipSpec(kind, seed, variant)
        for kind in kinds
        for seed in corpus_seeds(first_seed, seeds_per_kind)
        for variant in variants
    ]
    if user_dirs:
        from repho_ros.batch.discover import discover

        for unit in discover(list(user_dirs)):
            clips.append(ClipSpec(USER_KIND, -1, "file", str(unit.path), unit.name, unit.namespace, unit.kind))
    if not clips:
        raise InputError("corpus", "no clips (seeds_per_kind 0 and no user folder)")
    return clips


def corpus_manifest(clips: list[ClipSpec]) -> dict:
    """The corpus as JSON-able data: the clips, the reserved seed ranges and the noise rule."""
    return {
        "clips": [asdict(c) | {"id": c.clip_id} for c in clips],
        "suite_seeds": [SUITE_SEEDS.start, SUITE_SEEDS.stop - 1],
        "heldout_seeds": [HELDOUT_SEEDS.start, HELDOUT_SEEDS.stop - 1],
        "noisy_copy": "apply_noise(generate(kind, seed), None, seed): default NoiseConfig, noise seed = seed",
        "num_clips": len(clips),
    }


def clips_from_manifest(data: dict) -> list[ClipSpec]:
    """The clips of :func:`corpus_manifest`'s output."""
    fields = ("kind", "seed", "variant", "path", "name", "namespace", "unit_kind")
    return [ClipSpec(**{k: c[k] for k in fields if k in c}) for c in data["clips"]]

"""The one progress line of a training run (``repho refine``, ``repho batch``, the tracker nodes, bench/)."""

from __future__ import annotations


def format_progress(stats: dict, direction: str = "") -> str:
    """One progress line of :meth:`~repho_ros.train.refiner.Refiner.iterate`'s ``stats``.

    Iteration, samples, rate, episode length, eval SR-F (and where the evaluation rollout ended, by which
    termination rules; ``avg``: the averaged actor's SR-F), coverage, ETA. ``direction`` (a tracker node's)
    prefixes the line; ``exchange_s`` in ``stats`` (a tracker node's buffer exchange time [s]) adds a field, and
    so does ``rest`` (the runs of the other reading of a resting object, ``rest_trial.py``), and ``early_stop``
    says that the evaluations tracked the whole sequence often enough to end training before its budget.
    """
    eta = stats.get("eta_s", float("nan"))
    failed = stats.get("eval_failed_by", "")
    end = f" (ends f{stats['eval_last_frame']} {failed})" if failed and stats.get("evaluated") else ""
    eta_txt = "--:--" if eta != eta else f"{int(eta) // 60:d}:{int(eta) % 60:02d}"
    srf = stats.get("eval_sr_f", float("nan"))
    avg = stats.get("eval_avg_sr_f", float("nan"))
    avg_txt = f" avg {avg:.2f}" if avg == avg and stats.get("evaluated") else ""
    extra = f" | buffer {stats['exchange_s']:4.2f} s" if "exchange_s" in stats else ""
    extra += f" | rest {stats['rest']}" if stats.get("rest") else ""
    if stats.get("early_stop"):
        extra += f" | done: SR-B 1 in {stats['tracked_streak']} evaluations in a row, stopping early"
    return (
        f"{direction + ' ' if direction else ''}it {stats['iteration']:5d} | {stats['samples'] / 1000:8.1f}k samples "
        f"| {stats['samples_per_s']:6.0f} samples/s"
        f" | ep len {stats['mean_rollout_len']:6.1f} | SR-F {'  -  ' if srf != srf else f'{srf:.2f}'}{end}{avg_txt}"
        f" | updated {100 * stats['coverage']:3.0f}%{extra} | ETA {eta_txt}"
    )

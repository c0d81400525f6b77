"""What the batch prints: a line as each submission is done, and the summary at the end."""

from __future__ import annotations

from .outcome import BatchResult, Outcome

__all__ = ["progress_line", "summary"]


def progress_line(outcome: Outcome, done: int, total: int) -> str:
    """``[  3/40] 02-state-feedback alice: ok, 9/10 points (4.2 s)``, or FAILED and why."""
    if outcome.ok:
        status = "ok"
        if outcome.score is not None:
            status += f", {outcome.score:g}/{outcome.max_score:g} points"
            if outcome.needs_manual_grade:
                status += ", some to be graded by hand"
    else:
        first, *_ = (outcome.reason or outcome.status.value).splitlines() or [""]
        status = f"FAILED {first[:300]}"
    return (
        f"[{done:>3}/{total}] {outcome.assignment} {outcome.student}: {status} "
        f"({outcome.seconds:.1f} s)"
    )


def summary(result: BatchResult) -> str:
    """The batch in a few lines: graded, failed, time, and the mean score of each assignment."""
    workers = f"worker{'s' if result.jobs > 1 else ''}"
    lines = [
        f"graded {len(result.graded) - len(result.failed)} of {len(result.graded)} submissions, "
        f"failed {len(result.failed)}, in {result.seconds:.1f} s with {result.jobs} {workers}"
    ]
    by_assignment: dict[str, list[Outcome]] = {}
    for outcome in result.graded:
        by_assignment.setdefault(outcome.assignment, []).append(outcome)
    for assignment, rows in sorted(by_assignment.items()):
        mean = sum(r.score or 0.0 for r in rows) / len(rows)
        top = max(r.max_score or 0.0 for r in rows)
        lines.append(f"  {assignment}: {len(rows)} submissions, mean {mean:.2f} / {top:g}")
    for outcome in result.failed:
        lines.append(
            f"  {outcome.status.value} {outcome.assignment} {outcome.student}: {outcome.reason}"
        )
    return "\n".join(lines)

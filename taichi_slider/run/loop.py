"""The stepping loop of :func:`~taichi_slider.run.simulate.simulate`: advance in
chunks to each sample, record it, apply the stop rule and checkpoint; and the
:class:`~taichi_slider.run.result.Run` of a finished loop.

A solver that samples at once (``samples_at_once``: the exact solver in 1D) goes
through all the samples up to the next stop (the end, a steady-state check, a
checkpoint; about 1% of ``t_end`` with a progress bar) in one
:meth:`~taichi_slider.solvers.protocol.Solver.advance_sampled`, which records the
same numbers; an observer (``on_record``) looks at the engine at every sample, and
so keeps the sample-by-sample path."""

from __future__ import annotations

import time
from typing import Any

from .checkpoint import Checkpointer
from .record import Recorder, Schedule, UntilSteady, check_steady
from .result import Run

__all__ = ["Loop", "finished_run"]


class Loop:
    """The stepping loop of :func:`simulate`: advance in chunks to each sample (or
    through many at once), record it, then apply the stop rule (steady state) and
    checkpoint."""

    def __init__(
        self,
        engine,
        recorder: Recorder,
        schedule: Schedule,
        until: UntilSteady | None,
        ckpt: Checkpointer | None,
        start: float,
    ):
        self.engine, self.recorder, self.schedule = engine, recorder, schedule
        self.until, self.ckpt, self.start = until, ckpt, start
        self.stepping_seconds = 0.0
        self.earlier_wall = 0.0
        self.next_check = schedule.n_steps
        self.next_ckpt = schedule.checkpoint_steps
        self.steady = None

    def resume_from_checkpoint(self) -> bool:
        """Restore the engine, the record and the bookkeeping from the checkpoint, if
        there is a usable one; whether there was."""
        if self.ckpt is None:
            return False
        saved = self.ckpt.load(self.engine, self.schedule.cap_steps)
        if saved is None:
            return False
        self.recorder.resume(saved, self.engine)
        self.resume(saved)
        return True

    def resume(self, saved: dict[str, Any]) -> None:
        """Continue the bookkeeping of a checkpoint (the engine is restored)."""
        self.next_check = saved["next_check"]
        self.stepping_seconds = saved["stepping_seconds"]
        self.earlier_wall = saved["wall_seconds"]
        every = self.schedule.checkpoint_steps
        self.next_ckpt = (self.engine.steps_done // every + 1) * every

    @property
    def wall_seconds(self) -> float:
        return self.earlier_wall + time.perf_counter() - self.start

    def run(self, bar, first_sample: bool) -> None:
        engine, schedule = self.engine, self.schedule
        if bar is not None:
            bar.update(engine.steps_done)
        if first_sample:
            self.recorder.sample(engine)
        at_once = self.recorder.at_once and getattr(engine, "samples_at_once", False)
        while True:
            limit = schedule.limit(engine.steps_done, self.until is not None)
            if limit is not None and engine.steps_done >= limit:
                return
            if at_once:
                self._sample_at_once(self._sample_steps(limit, bar is not None), bar)
            else:
                self._advance_to(self._next_sample(limit), bar)
                self.recorder.sample(engine)
            if self._steady_now():
                return
            self._checkpoint_if_due()

    def _next_sample(self, limit: int | None, after: int | None = None) -> int:
        """The step of the next sample after ``after`` (default: now): the next
        multiple of ``record_steps``, or ``limit`` if that comes first."""
        every = self.schedule.record_steps
        done = self.engine.steps_done if after is None else after
        target = (done // every + 1) * every
        return target if limit is None else min(target, limit)

    def _sample_steps(self, limit: int | None, bar: bool) -> list[int]:
        """The samples to come up to the next stop (``limit``, a steady-state check
        or a checkpoint due; ~1% of ``t_end`` with a progress ``bar``): the steps
        of :meth:`_next_sample` up to the first at or after it."""
        done, schedule = self.engine.steps_done, self.schedule
        stops = [limit]
        if bar:
            stops.append(done + max(schedule.record_steps, schedule.n_steps // 100))
        if self.until is not None:  # always, where limit is None (no cap)
            stops.append(self.next_check)
        if self.ckpt is not None:
            stops.append(self.next_ckpt)
        stop = min((s for s in stops if s is not None and s > done), default=done)
        steps = [self._next_sample(limit)]
        while steps[-1] < stop:
            steps.append(self._next_sample(limit, steps[-1]))
        return steps

    def _sample_at_once(self, steps: list[int], bar) -> None:
        """Advance to each of ``steps`` and record there, in one call of the
        engine's :meth:`advance_sampled` (its time counts as stepping)."""
        done = self.engine.steps_done
        t0 = time.perf_counter()
        self.recorder.advance_sampled(self.engine, steps)
        self.stepping_seconds += time.perf_counter() - t0
        if bar is not None:
            bar.update(steps[-1] - done)

    def _advance_to(self, target: int, bar) -> None:
        engine = self.engine
        while engine.steps_done < target:
            n = min(self.schedule.chunk, target - engine.steps_done)
            t0 = time.perf_counter()
            engine.advance(n)
            self.stepping_seconds += time.perf_counter() - t0
            if bar is not None:
                bar.update(n)

    def _steady_now(self) -> bool:
        """The stop rule of a run until steady, checked every ``check_steps``."""
        if self.until is None or self.engine.steps_done < self.next_check:
            return False
        assert self.schedule.check_steps is not None  # set whenever until is
        self.next_check = self.engine.steps_done + self.schedule.check_steps
        self.steady = check_steady(self.recorder, self.until)
        return self.steady is not None and self.steady.reached

    def _checkpoint_if_due(self) -> None:
        if self.ckpt is None or self.engine.steps_done < self.next_ckpt:
            return
        every = self.schedule.checkpoint_steps
        self.next_ckpt = (self.engine.steps_done // every + 1) * every
        self.ckpt.write(
            self.engine,
            dict(
                self.recorder.lists,
                next_check=self.next_check,
                stepping_seconds=self.stepping_seconds,
                wall_seconds=self.wall_seconds,
            ),
        )


def finished_run(engine, recorder: Recorder, loop: Loop, info: dict[str, Any]) -> Run:
    """The :class:`Run` of a finished loop."""
    scene = engine.scene
    updates = scene.realizations * scene.n_blocks * engine.steps_done
    return Run(
        scene=scene,
        t=recorder.array("times"),
        stuck_fraction=recorder.array("stuck"),
        energy=recorder.array("energy"),
        state=engine.get_state(),
        wall_seconds=loop.wall_seconds,
        stepping_seconds=loop.stepping_seconds,
        block_updates_per_second=updates / max(loop.stepping_seconds, 1e-12),
        info=info,
        work=recorder.array("work") if scene.has_plate else None,
        dissipated=recorder.array("dissipated") if scene.has_friction else None,
    )

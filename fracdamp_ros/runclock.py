"""The run's one clock: plant time, run steps and ROS stamps, in one place
(pure Python, no rclpy: tested with numbers, test_runclock.py).

Three counts of time, and their names everywhere in the package:

* **steps since reset** (``plant.n_steps``): the plant's own count, back to
  0 at every reset or initial deflection; plant time = that × dt;
* **run step** (``run_step``): steps since the start of the run; a reset
  does not set it back (``base_steps`` keeps the steps before it), so that
  stamps, the recording and the inputs' steps never go back;
* **stamp**: the ROS time (s) of a run step: ``offset`` + run time, where
  ``offset`` is the ROS time of run time 0.  It is set when the clock is
  anchored: at the start (free real time: the system time then; the
  plant's own /clock: 0; an external /clock: its first value) and again
  when the clock source changes (``use_sim_time`` switched at run time).
"""
from __future__ import annotations


class RunClock:
    """Plant time ↔ run step ↔ stamp for a plant of step ``dt`` (s)."""

    def __init__(self, dt: float, offset: float = 0.0):
        self.dt = float(dt)
        self.offset = float(offset)     # ROS time (s) of run time 0
        self.base_steps = 0             # run steps taken before the last reset
        self.anchored = False           # anchor() called: offset is the run's

    # ---- conversions ------------------------------------------------------
    def run_step(self, steps_since_reset: int) -> int:
        """The run step of the plant's step count since its last reset."""
        return self.base_steps + int(steps_since_reset)

    def run_time(self, plant_t: float) -> float:
        """Run time (s) of plant time ``plant_t`` (time since the last reset)."""
        return self.base_steps * self.dt + plant_t

    def stamp(self, plant_t: float):
        """The stamp (ROS time, s) of plant time ``plant_t`` (a float or an array)."""
        return plant_t + (self.base_steps * self.dt + self.offset)

    def stamp_of_step(self, run_step: int) -> float:
        """The stamp of the instant run step ``run_step`` starts."""
        return self.offset + run_step * self.dt

    def to_run(self, stamp_s: float) -> float:
        """A stamp (ROS time, s) as run time (s)."""
        return stamp_s - self.offset

    # ---- changes ----------------------------------------------------------
    def anchor(self, ros_now: float, plant_t: float) -> None:
        """Make the plant's present (plant time ``plant_t``) the ROS time ``ros_now``."""
        self.offset = ros_now - self.run_time(plant_t)
        self.anchored = True

    def reset(self, steps_since_reset: int) -> None:
        """The plant is reset after ``steps_since_reset`` steps: run steps go on from there."""
        self.base_steps += int(steps_since_reset)

# The 1-DOF fractional oscillator of the paper's section 2 (m = c = k = 1).
/**/shaft:
  ros__parameters:
    model: oscillator
    oscillator:
      m: 1.0
      c: 1.0
      k: 1.0
      alpha: 0.5
    time_step: 0.001
    substeps: 32          # internal steps per time_step (accuracy at no run-time cost)
    real_time_factor: 1.0
    publish_rate: 100.0

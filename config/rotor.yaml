# A spinning rotor on two fractional bearings: a 1 m, 50 mm steel shaft in
# 12 elements, a 10 kg disk at mid-span with its unbalance, an x-y probe pair
# at the disk.  Its first forward critical speed (Campbell) is 238 rad/s
# (its first modes, 38 Hz, move little with speed).  Drive it with joint_commands on the joint `spin`:
# a velocity is a speed command (ramped at rotor.max_acceleration), an
# effort a motor torque (N m).
# ros2 run fracdamp_ros shaft_node --ros-args --params-file config/rotor.yaml
/**/shaft:
  ros__parameters:
    model: rotor
    shaft:
      length: 1.0
      diameter: 0.05
      youngs_modulus: 210.0e9
      density: 7850.0
      elements: 12
    bearings: [left, right]
    bearing_left:
      position: 0.0
      k: 1.0e6            # N/m, both directions (kxx, kyy to make it anisotropic)
      c: 500.0            # N s^alpha/m
      alpha: 0.7
    bearing_right:
      position: -1.0      # the right end
      k: 1.0e6
      c: 500.0
      alpha: 0.7
    disks: [disk]
    disk_disk:
      position: 0.5
      m: 10.0             # kg
      id: 0.05            # kg m^2
      ip: 0.1
    unbalances: [disk]
    unbalance_disk:
      position: 0.5
      magnitude: 1.0e-4   # kg m (10 g at 10 mm)
      phase: 0.0
    probes: [px, py]
    probe_px:
      position: 0.5
      angle: 0.0          # rad from x towards y
    probe_py:
      position: 0.5
      angle: 1.5707963267948966
    rotor:
      speed: 150.0        # rad/s at launch
      max_acceleration: 100.0
      max_speed: 1000.0
      modes_speed_step: 0.01
      band: 20.0
    time_step: 0.001
    substeps: 128
    real_time_factor: 1.0
    publish_rate: 100.0
    end_displacement_rate: 1000.0   # probes at 1 kHz
    history: soe
    form: caputo
    modal:
      modes: 8
    sync:
      inputs: [joint_commands]
    mcap:
      enabled: true
      directory: runs

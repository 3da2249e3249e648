# The paper's shaft (Zarraga et al. 2019, section 3): L = 1 m, d = 0.04 m,
# E = 210 GPa, rho = 7900 kg/m^3, 60 elements, k = 1e4 N/m, c = 50 N s^a/m.
# ros2 run fracdamp_ros shaft_node --ros-args --params-file config/shaft.yaml
/**/shaft:
  ros__parameters:
    model: shaft
    shaft:
      length: 1.0
      diameter: 0.04
      youngs_modulus: 210.0e9
      density: 7900.0
      elements: 60
    bearing_left:
      k: 1.0e4
      c: 50.0
      alpha: 1.0
    bearing_right:
      k: 1.0e4
      c: 50.0
      alpha: 1.0
    time_step: 0.001
    substeps: 32          # internal steps per time_step (accuracy at no run-time cost)
    real_time_factor: 1.0
    publish_rate: 100.0
    end_displacement_rate: 0.0
    history: soe
    form: caputo
    modal:
      modes: 10
    force:
      node: -1
    seismic:
      end_displacement: 0.003
    mcap:
      enabled: true
      directory: runs

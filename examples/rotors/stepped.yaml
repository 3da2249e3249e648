# A stepped, bored rotor on two fractional bearings, as a fracdamp_ros rotor
# file (`fracdamp campbell|unbalance --rotor FILE`).  SI units throughout:
# lengths and diameters in m, masses in kg, inertias in kg m^2, E in Pa,
# rho in kg/m^3, k in N/m, c in N s^alpha/m (viscous cross terms N s/m),
# unbalance m e in kg m, angles and phases in rad.
materials:
  shaft_steel: {E: 2.05e11, rho: 7850.0, poisson: 0.29}
shear: true              # Timoshenko elements (Cowper's shear coefficient); false: Rayleigh
rotary_inertia: true
gyroscopic: true
sections:                # left to right; id 0 = solid
  - {length: 0.10, od: 0.050, material: shaft_steel, elements: 2}             # journal
  - {length: 0.60, od: 0.080, id: 0.030, material: shaft_steel, elements: 8}  # bored body
  - {length: 0.10, od: 0.050, material: shaft_steel, elements: 2}             # journal
  - {length: 0.15, od: 0.040, material: shaft_steel, elements: 2}             # overhung seat
disks:
  - {position: 0.40, width: 0.05, od: 0.35, id: 0.08, material: steel}         # impeller, from its geometry
  - {position: 0.95, m: 4.0, id: 0.008, ip: 0.015}                              # coupling hub, by its inertias
bearings:
  - {name: drive_end, position: 0.05, k: 2.0e7, c: 4.0e4, alpha: 0.5}
  - {name: free_end, position: 0.75, kxx: 2.0e7, kyy: 3.0e7, cxx: 4.0e4, alpha_x: 0.5}
unbalances:
  - {position: 0.40, magnitude: 2.0e-4, phase: 0.0}
probes:
  - {name: px, position: 0.40, angle: 0.0}

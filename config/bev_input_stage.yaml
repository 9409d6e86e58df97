# gear_twin embedded default: the input stage of the BEV gearbox of
# Du, Hu, Mao, Zhang, Machines 2021, 9(10), 226 (Table 2), with the documented
# defaults of DESIGN.md section 5 for what the paper does not give.
# Units are in the key names. A user file may give only the keys it changes: it is
# merged over this file.

gear_pair:                      # [pinion, gear] where a pair of values is given
  teeth: [22, 59]               # Table 2
  hand: [right, left]           # Table 2 (RH pinion, LH gear)
  normal_module_mm: 2.0         # Table 2
  normal_pressure_angle_deg: 18.5
  helix_angle_deg: 32.0
  face_width_mm: [33.0, 31.5]
  profile_shift: [0.4578, -0.31]
  center_distance_mm: null      # null: from the profile-shift sum (inv alpha_wt equation)
  tip_diameter_mm: null         # null: d + 2 m_n (h_aP* + x - k), k = tip shortening
  bore_diameter_mm: [0.0, 0.0]  # blank bore for masses / inertias (not published: solid blanks)

material:
  youngs_modulus_GPa: 210.0     # Table 2
  poisson_ratio: 0.3            # DESIGN.md 5
  density_kg_m3: 7850.0         # DESIGN.md 5

basic_rack:                     # ISO 53 type, DESIGN.md 5
  addendum_coefficient: 1.0     # h_aP / m_n
  dedendum_coefficient: 1.25    # h_fP / m_n
  root_radius_coefficient: 0.38 # rho_fP / m_n

supports:                       # DESIGN.md 5 (published reproduction of the 22/59 pair)
  radial_N_per_m: [8.08e8, 3.98e8]
  axial_N_per_m: [6.85e8, 3.16e8]
  # Tilt stiffness is not published: k_tilt = k_radial * L^2 / 4 for two bearings at a
  # span L = 100 mm (our choice), i.e. 2.02e6 and 0.995e6 N m/rad.
  tilt_Nm_per_rad: [2.02e6, 0.995e6]
  damping_ratio: 0.02           # support damping c = 2 zeta sqrt(k m) (not published: our choice)

dynamics:
  mesh_damping_ratio: 0.1       # xi of Eq. 17 (paper: 0.1), c_m = 2 xi sqrt(k_m m_e)
  helix_projection: base        # base: project with the base helix angle beta_b (physical);
                                # reference: the paper's beta in Eqs. 13-16
  harmonics: 48                 # mesh harmonics kept by the harmonic-balance solver
  mass_kg: null                 # null: from the blank geometry
  polar_inertia_kg_m2: null     # null: from the blank geometry
  diametral_inertia_kg_m2: null # null: from the blank geometry
  model: lumped                 # lumped: the 12-DOF model; shafts: the shaft-bearing system
                                # of the shafts section (docs/system-model.md)

ltca:
  positions_per_mesh_cycle: 48
  points_per_contact_line: 48
  fit_loads_Nm: [100.0, 250.0, 400.0]   # the three loads of the Eq. 23 fit
  stiffness_definition: secant  # secant: K = P / Z (Eq. 21, the paper); tangent: dP/dZ
  compliance: slice             # tooth compliance: slice (analytic) or fe (docs/fe-compliance.md)

modification:
  # How the paper's coefficients are read (DESIGN.md 4, docs/surfaces-tca.md):
  # profile: y_a = a u^2 with u, y_a in mm and the vertex on the generating pitch line
  # (Table 3's a gives 46-66 um of relief at the pinion tip of the active profile).
  # axial: y_g = b z_g^2 with z_g and y_g in this unit. The printed b gives, at the pinion
  # face ends (z = +/-16.5 mm): read in mm 0.48-1.26 mm of crown (a quarter of the tooth
  # gone: not physical); in m 0.5-1.3 um (below the grating resolution, no effect on the
  # load distribution); in cm 48-126 um. With cm, our LTE of scheme 1 at 100 N m is the
  # closest to the paper's (8.4" ours vs 6.9" simulated / 6.8" measured; mm: 16.3", m: 3.1",
  # `gear-twin ltca --torque 100 --scheme scheme1` with this key changed). Default: cm.
  axial_length_unit: cm
  bounds:                       # search box of the genetic algorithm (physical amounts);
                                # it contains the four Table 3 schemes as read above
    tip_relief_um: [0.0, 80.0]  # relief at the pinion tip of the active profile
    crown_um: [0.0, 150.0]      # crown height at the pinion face ends

operating:                      # the working range (Section 3.2)
  loads_Nm: [100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0]   # pinion torque
  speeds_rpm: [5000.0]          # pinion (input) speed
  weights: null                 # duty-cycle weights, one per load x speed; null: equal (Eq. 34)

lte_experiment:                 # Section 3.1
  torque_Nm: 100.0
  speed_rpm: 14.0
  scheme: scheme1

grating:                        # HEIDENHAIN RPN 886 model
  lines: 90000
  interpolation: 4096           # electronic interpolation steps per signal period
  accuracy_arcsec: 1.0          # +/- system accuracy (once-per-revolution + harmonics)
  error_harmonics: [1, 2, 3]    # orders of the systematic error per revolution
  noise_arcsec: 0.05            # 1-sigma position noise
  seed: 886

optimizer:
  population: 40
  generations: 40
  seed: 1

schemes:                        # Table 3 of the paper, as printed
  - {name: scheme1, label: "Scheme 1 (optimum at 100 N m)", a: 1.048e-2, b: 1.840e-3}
  - {name: scheme2, label: "Scheme 2 (optimum at 300 N m)", a: 8.600e-3, b: 3.950e-3}
  - {name: scheme3, label: "Scheme 3 (optimum at 400 N m)", a: 8.540e-3, b: 4.890e-3}
  - {name: scheme4, label: "Scheme 4 (full working range)", a: 7.450e-3, b: 2.540e-3}

paper_reference:                # printed values, for comparison only (never used as results)
  lte_experiment_ptp_arcsec: {simulated: 6.9, measured: 6.8}
  table4_rms_m_s2:              # rows: loads 100..400 N m; columns scheme1..4, unmodified
    loads_Nm: [100, 150, 200, 250, 300, 350, 400]
    scheme1: [10.1806, 8.2216, 10.9045, 10.9960, 9.4872, 11.3276, 11.5764]
    scheme2: [40.0622, 18.0759, 7.8333, 5.6143, 2.2351, 3.6645, 6.9905]
    scheme3: [40.3820, 34.7084, 14.0231, 7.9189, 7.1550, 4.7836, 5.6930]
    scheme4: [12.6791, 6.6689, 5.9006, 1.3355, 3.6751, 6.5724, 10.7864]
    unmodified: [12.8866, 15.2156, 13.6982, 10.7765, 10.1485, 10.7539, 12.6968]
    average: {scheme1: 10.3849, scheme2: 12.0680, scheme3: 16.3806, scheme4: 6.8026, unmodified: 12.3109}

objective:                      # options of Eq. 35
  mesh_harmonics: null          # keep the mesh harmonics 1..N in X; null: all (the paper)

uncertainty:                    # `gear-twin uncertainty`: plausible values of what the paper
                                # does not publish; each value is one variant (docs/uncertainty.md)
                                # the four compliance parameters: FE calibration (ours)
                                # +- ~1-2 standard errors of the fit, widened to the FE's ~4 %
  solid_blank_hf: [2.0, 3.0]    # Sainsot h_f = r_f / r_int of a solid blank (ours 1.4 +- 0.59)
  coupling_length_factor: [0.6, 1.0]  # face coupling lambda / whole depth (ours 0.84 +- 0.056)
  rim_coupling: [0.21, 0.47]    # kappa of Eq. 5, adjacent teeth (ours 0.37 +- 0.02)
  beam_compliance_factor: [0.6, 1.05] # x slice beam compliance, Eq. 2 (ours 0.82 +- 0.26)
  section: [transverse]         # slice direction (ours: normal to the helix)
  support_damping_ratio: [0.01, 0.05] # supports' zeta (ours 0.02)
  tilt_factor: [0.25, 4.0]      # x the tilt stiffnesses of the supports (ours 1)
  mesh_damping_ratio: [0.05, 0.15]    # xi of Eq. 17 (paper 0.1)
  torsion_projection: [printed] # Eq. 13 torsion term: printed R theta cos(phi) cos(beta)
                                # (ours: consistent R theta cos(beta))
  bearing_stiffness_factor: [0.5, 2.0]  # x bearing (lumped: support) stiffness (ours: preload
                                # and fits move a rolling bearing's stiffness ~2x)
  shaft_stiffness_factor: [0.8, 1.25]   # x E of the shafts (shafts model only; ours: +-5 %
                                # of the seat diameters is +-20 % of E I)
  mass_factor: [0.8, 1.25]      # x blank masses / inertias (and shaft density; ours: hubs,
                                # bearing rings, nuts are not modelled)
vehicle:                        # the BEV of the duty cycle (issue 14; our assumptions, not the
                                # paper's): the motor drives the pinion directly
  mass_kg: 2100.0               # test mass
  rotating_mass_factor: 1.04    # equivalent mass of wheels, shafts, rotor / mass
  wheel_radius_mm: 340.0        # dynamic rolling radius
  overall_ratio: 9.0            # motor speed / wheel speed (this stage x final drive)
  driveline_efficiency: 0.97    # motor -> wheel
  drag_area_m2: 0.62            # C_d A
  air_density_kg_m3: 1.2
  rolling_resistance: 0.009
  motor_max_torque_Nm: 400.0    # the paper's top load
  motor_max_power_kW: 150.0
  motor_max_speed_rpm: 16000.0

duty_cycle:                     # speed trace -> torque x speed histogram -> Eq. 34 weights
  trace: wltp_class3b           # shipped WLTC class 3b table, or a CSV path (time_s, speed_km_h)
  torque_bin_Nm: 25.0           # pinion torque bin width
  speed_bin_rpm: 1000.0         # pinion speed bin width
  min_weight: 0.005             # bins below this share of the drive time are dropped
  # loads of the three-load TVMS fit (Eq. 23) of the duty-cycle objective: the fit is an
  # interpolation, and ltca.fit_loads_Nm (100-400 N m) extrapolated to a WLTC's 10 N m
  # gives negative stiffness for a large tip relief. null: the lowest and highest torque of
  # the map's conditions and their geometric mean
  fit_loads_Nm: null
drive_line:                     # the rig's drive line (issue 14; docs/drive-line.md)
                                # ASSUMED values of a ~100 kW test bench, not measured
  motor_inertia_kg_m2: 0.05     # drive motor rotor
  brake_inertia_kg_m2: 0.15     # load machine (brake) rotor
  input_coupling_Nm_per_rad: 3.0e4    # torsional stiffness motor -> pinion shaft
  output_coupling_Nm_per_rad: 6.0e4   # torsional stiffness gear shaft -> brake
  coupling_damping_ratio: 0.05  # c = 2 zeta sqrt(k J1 J2/(J1 + J2)) per coupling
  speed_kp_Nm_s_per_rad: 3.0    # PI speed controller of the drive (T = kp e + ki int e)
  speed_ki_Nm_per_rad: 70.0     # with J ~ 0.072 kg m^2: omega_n ~ 31 rad/s, zeta ~ 0.7
  ripple_orders: [6.0, 12.0]    # motor torque ripple, orders per motor revolution
  ripple_amplitudes_Nm: [2.0, 1.0]
  runup_speed_rpm: 8000.0       # gear-twin rig --scenario run-up: 0 -> this speed
  runup_duration_s: 10.0        # in this simulated time (linear speed ramp)
  runup_torque_Nm: 250.0        # brake torque referred to the pinion (N m)
  sample_rate_Hz: 65536.0       # fixed time step of the drive-line stepper (1/dt)
  block_samples: 1024           # samples per /rig/runup block message
shafts:                         # dynamics.model: shafts (docs/system-model.md). ALL values
                                # below are OUR assumption for the paper's rig (the paper
                                # publishes only the supports' stiffness): two bearings 100 mm
                                # apart with the gear midway, bearing stiffness chosen so that
                                # shaft + bearings at the gear give supports.* (radial, axial;
                                # the tilt follows as k_radial L^2/4, the supports' own rule)
  pinion:                       # along +z from the motor end
    segments:                   # ours: stub, bearing seat to bearing seat, stub
      - {length_mm: 50.0, outer_diameter_mm: 30.0, inner_diameter_mm: 0.0}
      - {length_mm: 100.0, outer_diameter_mm: 40.0, inner_diameter_mm: 0.0}
      - {length_mm: 50.0, outer_diameter_mm: 30.0, inner_diameter_mm: 0.0}
    gear_at_mm: 100.0           # ours: midway between the bearings
    bearings:                   # ours (fitted: the gear node sees supports.*[0])
      - {at_mm: 50.0, radial_N_per_m: 2.9364e9, axial_N_per_m: 3.6627e8, tilt_Nm_per_rad: 0.0,
         radial_damping_Ns_per_m: 0.0, axial_damping_Ns_per_m: 0.0}
      - {at_mm: 150.0, radial_N_per_m: 2.9364e9, axial_N_per_m: 3.6627e8, tilt_Nm_per_rad: 0.0,
         radial_damping_Ns_per_m: 0.0, axial_damping_Ns_per_m: 0.0}
    coupling_at_mm: 0.0         # drive_line.input_coupling to the motor rotor (ours)
  gear:                         # along +z from the free end
    segments:                   # ours
      - {length_mm: 50.0, outer_diameter_mm: 40.0, inner_diameter_mm: 0.0}
      - {length_mm: 100.0, outer_diameter_mm: 55.0, inner_diameter_mm: 0.0}
      - {length_mm: 50.0, outer_diameter_mm: 40.0, inner_diameter_mm: 0.0}
    gear_at_mm: 100.0           # ours
    bearings:                   # ours (fitted: the gear node sees supports.*[1])
      - {at_mm: 50.0, radial_N_per_m: 2.3313e8, axial_N_per_m: 1.6054e8, tilt_Nm_per_rad: 0.0,
         radial_damping_Ns_per_m: 0.0, axial_damping_Ns_per_m: 0.0}
      - {at_mm: 150.0, radial_N_per_m: 2.3313e8, axial_N_per_m: 1.6054e8, tilt_Nm_per_rad: 0.0,
         radial_damping_Ns_per_m: 0.0, axial_damping_Ns_per_m: 0.0}
    coupling_at_mm: 200.0       # drive_line.output_coupling to the brake rotor (ours)
  element_length_mm: 10.0       # longest Timoshenko element (ours)
  retained_modes: null          # null: fixed-interface modes per shaft by the convergence check
  frequency_limit_Hz: 30000.0   # ... every shaft mode below this (ours: 4x the main mesh mode)
  convergence_tolerance: 0.001  # ... within this relative error of the unreduced shaft
misalignment:                   # lead slope deviations, um over the face along the line of action
  f_ma_um: 0.0                  # mesh misalignment (ISO 6336-1 f_ma); > 0 opens the gap at z = +b/2
  f_hb_um: 0.0                  # helix slope deviation of the pinion (ISO 1328 f_Hbeta)
  shaft_deflection: false       # add the shafts' static tilt under load (12-DOF static solution)
  lead_slope_bounds_um: [0.0, 0.0]   # GA bounds of the lead slope correction (equal: not a variable)

tolerance:                      # distribution of the robust objective (optimize --robust)
  f_ma_range_um: [-10.0, 10.0]  # mesh misalignment, uniform
  iso1328_grade: 6              # tip relief +- f_Halpha, crown +- f_fbeta, lead slope +- f_Hbeta
  scale: 1.0                    # factor on the ISO 1328 tolerances (0: misalignment only)
  points: 5                     # quadrature nodes (rank-1 lattice, centred)
verification:                   # the answer re-ranked beyond the GA grid (docs/verification.md)
  candidates: 20                # the GA's best distinct designs re-evaluated
  fine_positions_per_mesh_cycle: null   # null: ltca.positions_per_mesh_cycle
  fine_points_per_contact_line: null    # null: twice ltca.points_per_contact_line
  fe: auto                      # auto: also with ltca.compliance fe when its cache exists; off
  tie_tolerance_um: null        # amounts closer than this are equivalent; null: ISO 1328 grade
fe_mesh:                        # FE tooth model of ltca.compliance: fe (docs/fe-compliance.md)
  flank_size_modules: 0.5       # triangle size on the loaded tooth, in normal modules
  body_size_modules: 2.0        # triangle size at the rim
  layer_size_modules: 1.5       # layer thickness along the face
  rim_depth_modules: 8.0        # rim cut (clamp) this far below the root circle (or at the bore): the clamp-depth study
  grid_roll: 8                  # flank load points along the path of contact
  grid_face: 12                 # flank load points across the face
  rim_coupling: true            # couple adjacent tooth pairs through the rim (FE response)
  segment_teeth: 7              # teeth of the FE segment (odd; docs: the width study)
slice_compliance:               # free parameters of ltca.compliance: slice (docs/fe-compliance.md)
  section: normal               # normal: helical plate slices; transverse: spur slices
  solid_blank_hf: 1.4           # Sainsot h_f of a solid blank (fit range 1.4-7)
  coupling_length_factor: 0.84  # face coupling length / whole depth (Pasternak kernel)
  rim_coupling: 0.37            # foundation share of adjacent teeth (|k| <= 0.5)
  beam_compliance_factor: 0.82  # multiplier of the slice beam compliance (bending, shear, axial)
  # these four are the least-squares fit to the FE of this pair (they do not transfer to
  # other pairs: docs/fe-compliance.md, hold-out pairs); for another pair run
  # `gear-twin fe-compliance --calibrate --config yours.yaml` and paste its values here

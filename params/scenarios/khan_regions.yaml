# The convergence regions of Khan's law over (u0, lambda) (Khan 2003 §5.4, eq. 5.31, eq. 5.35).
scenario:
  name: khan_regions
  description: >
    y'' = 1 + u (eq. 5.31, F/G = 1) from y = 1 at rest at a 1 ms step, Khan's law with u0 = 1.5, lambda = 3, k = 1, W = 1 inside the sufficient region lambda > u0 > F/G = 1: y stays within 0.02 from about 12 s and is below 0.01 by 20 s. The law accepts lambda <= u0 here (allow_nonconvergent), so hosm sweep can map the whole (u0, lambda) plane of §5.4.
  mode: lockstep
  duration: 20.0
  record:
    storage: mcap
    compression: zstd
  nodes:
    - executable: plant
      params_files: [examples/double_integrator.yaml]
      parameters:
        variant: drift_1
        dt: 0.001
    - executable: controller
      params_files: [examples/khan_drift.yaml]
      parameters:
        dt: 0.001
        u0: [1.5]
        lam: [3.0]
        k: [1.0]
        W: [1.0]
        allow_nonconvergent: true

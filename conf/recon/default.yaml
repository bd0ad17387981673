# Stage reconstruct_object: the object mesh without CAD (paper: neural object field guided coarse-to-fine mesh).
# Units: metres unless a key says mm. Every key is required (egoaero.config.build).
method: neural             # neural | tsdf (the TSDF-fusion baseline)
refine: none               # none | mesh_file (align an external, e.g. SAM3D, mesh onto M_coarse)
refine_mesh: ""            # recon.refine=mesh_file: path of that mesh
mesh_resolution: 96        # marching-cubes grid per axis over the field's cube
frame_stride: 0            # views: the keyframes only; N > 0 adds every Nth tracked frame (measured worse on the
                           # demos: 4.2 -> 9.4 mm Chamfer on the mug, small pose errors thicken the surface)
neural:                    # Omega_theta: positional encoding + MLP (SDF residual on a sphere prior, grey value)
  frequencies: 6
  hidden: 64
  layers: 3
  truncation: 0.01         # half-width of the surface band
  pixel_stride: 2          # keyframe pixels used (every 2nd row and column)
  rays_per_step: 1024
  surface_samples: 4
  free_samples: 4
  eikonal_points: 1024
  iterations: 1500
  learning_rate: 0.005
  margin: 0.2              # the field's cube: the observed extent grown by 20%
  weights: {surf: 10.0, free: 1.0, occ: 1.0, rgb: 0.1, eik: 0.1, support: 1.0}
  device: cpu              # torch device (cuda when there is one)
  seed: 0
tsdf:                      # the baseline (recon.method=tsdf)
  voxel_size: 0.002
  truncation: 0.008
  extent_factor: 1.6
align:                     # refine-and-align: PCA hypotheses + robust scaled ICP
  samples: 4000
  iterations: 40
  kernel_mm: 2.0
  trim: 0.9
  stop_rel: 1.0e-5
  seed: 0
coacd:                     # convex decomposition for simulation
  threshold: 0.08
  max_convex_hull: 16
  seed: 0

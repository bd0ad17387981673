# Stage reconstruct_object: the object mesh without CAD (paper: neural object field guided coarse-to-fine mesh).
# Units: metres unless a key says mm. Every key is required (egoaero.config.build).
method: neural             # neural | tsdf (the TSDF-fusion baseline)
refine: none               # none | mesh_file (align an external, e.g. SAM3D, mesh onto M_coarse)
refine_mesh: ""            # recon.refine=mesh_file: path of that mesh
mesh_resolution: 96        # marching-cubes grid per axis over the field's cube
frame_stride: 0            # views: the keyframes only; N > 0 adds every Nth tracked frame (measured worse on the
                           # demos: 4.2 -> 9.4 mm Chamfer on the mug, small pose errors thicken the surface)
view_margin_px: 160        # each view's crop around the object: what a view can show empty (carving) ends there
neural:                    # Omega_theta: positional encoding + MLP (SDF residual on a sphere prior, grey value)
  frequencies: 6
  hidden: 64
  layers: 3
  truncation: 0.01         # half-width of the surface band
  pixel_stride: 2          # keyframe pixels used (every 2nd row and column)
  rays_per_step: 1024
  object_ray_share: 0.5    # of each step's rays, from object pixels (the rest: background and hand)
  surface_samples: 4
  free_samples: 4
  eikonal_points: 1024
  iterations: 1500
  learning_rate: 0.005
  margin: 0.2              # the field's cube: the observed extent grown by 20%
  hull_band_px: 2          # background pixels this close to the silhouette carve nothing (pose error)
  weights: {surf: 10.0, free: 1.0, occ: 1.0, rgb: 0.1, eik: 0.1, support: 1.0, sym: 3.0}
  refine_poses: false      # refine the keyframe poses jointly with the field (the first keyframe anchors);
                           # off: on the hard sets it moved poses up to 28 mm (bottle: 1.28 -> 2.37 mm Chamfer);
                           # the symmetry priors are found on the initial poses and stay where those put them
  pose_learning_rate: 0.001
  pose_warmup: 0.2         # share of the iterations before the poses move
  symmetry:                # the unseen surface of a surface of revolution (egoaero.recon.symmetry): L_sym
    enabled: true
    bin_mm: 4.0            # cross-sections along the axis, each fitted with a circle
    min_bin_points: 20
    min_arc_deg: 120.0     # a cross-section cell on it covers this much of its circle about the axis
    inlier_mm: 1.5         # on the surface of revolution: within this of the cross-section's circle ...
    min_inliers: 0.6       # ... this share of the observed surface, or no prior
    sphere_min_inliers: 0.8  # this share within inlier_mm of one sphere: the whole sphere is the prior (a ball)
    turns: 24              # the inliers turned by 15 deg steps
    carve_margin_mm: 2.0   # copies tested this far inside their circle against the views' free space ...
    max_carved: 0.1        # ... more than this share seen past: no prior
    max_points: 6000
    normal_neighbours: 16  # normals for the axis the surface normals meet (tilted objects): PCA of neighbours
    seed: 0
  mirror:                  # no surface of revolution: the planes it is mirror-symmetric about (egoaero.recon.mirror)
    enabled: true
    sample_points: 2000    # observed points the planes are proposed and scored on
    pairs: 200000          # random point pairs vote for the plane that swaps them ...
    direction_bins: 2000   # ... binned by normal (Fibonacci sphere, about 4.5 deg apart) ...
    offset_bin_mm: 3.0     # ... and offset
    normal_deg: 20.0       # a pair votes when one's normal mirrored lies within this of the other's
    neighbours: 16         # the normals' PCA neighbourhood ...
    max_variation: 0.05    # ... points with more surface variation (creases) are not compared
    candidates: 24         # the strongest bins refined (ICP) and scored ...
    offset_reach_mm: 10.0  # ... their offsets searched this far either side
    iterations: 5
    inlier_mm: 2.0         # a reflection this near the observed surface (normals within normal_deg) agrees
    min_support: 0.2       # share of the off-plane surface that must agree: a mirror plane
    max_planes: 3
    min_angle_deg: 60.0    # between planes that compose (near orthogonal: a box's three)
    carve_margin_mm: 2.0   # reflections tested this far inward against the views' free space ...
    max_carved: 0.1        # ... more than this share seen past: the plane is rejected
    max_points: 6000
    seed: 0
  tube:                    # circular cross-sections about a spine that may bend (egoaero.recon.tube): a banana's
    enabled: true          # hidden concave side, a tool's shaft; beside a surface of revolution, only where it
    seeds: 600             # does not fit. Cross-sections fitted at this many observed points
    neighbourhood_mm: 8.0  # the seed's neighbours whose normals give the first spine direction ...
    min_turn_deg: 5.0      # ... turning less than this: flat, no section
    slab_mm: 2.5           # a section: observed points this near the plane normal to the spine ...
    reach_mm: 50.0         # ... and this near the seed
    iterations: 3          # the spine direction re-estimated from the section's normals
    inlier_mm: 1.5         # on the circle: within this of it
    min_points: 10         # a section needs this many points on its circle ...
    min_arc_deg: 100.0     # ... whose normals turn through this much of it (120: the tool's shaft lost) ...
    max_gap_deg: 20.0      # ... without a gap wider than this (a box's edge: two directions 90 deg apart) ...
    max_gap_mm: 3.0        # ... or than this along the circle, whichever is wider (a thin shaft's few points)
    max_radius_mm: 60.0
    min_share: 0.2         # of the seeds, this share gives a circle, or no tube
    part_share: 0.2        # beside a surface of revolution: more than this share of the surface off it (a
                           # ball's 9% off its sphere is noise and fingers, which are tubes too: 1.5 -> 9.4 mm)
    step_deg: 10.0         # each circle completed by points this far apart
    carve_margin_mm: 2.0   # a circle's points tested this far inside it against the views' free space ...
    max_carved: 0.1        # ... more than this share seen past: the circle is dropped
    max_points: 6000
    seed: 0
  prior_offset_mm: 2.0     # a prior's point: the field reads +-this this far out / in along its normal (L_sym)
  prior_free_mm: 0.0       # ... and outside out to this along it, where no other known surface comes near
  convex_bound: false      # nothing of the object beyond the convex hull of the observed surface, the prior's
  convex_margin_mm: 3.0    # points and their shadows on the table, grown by this. Off: on the seed-100 sets it
                           # took accuracy 1.44 -> 1.30 mm (clean), 1.78 -> 1.67 (hard), but cut what no view saw
                           # (a mug's handle, a held jar's bottom: Chamfer 2.25 -> 2.99 mm) and cost 7% more time
  convex_points: 6000      # the hull of an even subsample of those points
  device: cpu              # torch device (cuda when there is one)
  seed: 0
support:                   # the table the object stood on: beyond it is outside (egoaero.recon.support)
  enabled: true
  inlier_mm: 3.0           # RANSAC on each keyframe crop's background pixels
  min_points: 300
  min_inlier_share: 0.6    # of the background: the crop's background is that plane
  contact_mm: 20.0         # the object's lowest observed points touch it (after its table pixels are removed): a
                           # camera above misses an object's lowest band (a jar's rim under its bulge, a ragged
                           # mask: 8.8 mm clean, 12 mm hard), a lifted one is far higher; a plane below a slightly
                           # lifted object still bounds it (10 -> 20: held jar hard 2.25 -> 1.92 mm Chamfer)
  max_points: 5000
  trials: 200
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

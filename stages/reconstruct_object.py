"""DVC stage `reconstruct_object`: the object mesh without CAD from track_object's keyframes (neural object field
or the TSDF baseline, chosen by `recon.method`; optional refinement by an external mesh), with convex parts."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("reconstruct_object", __doc__)

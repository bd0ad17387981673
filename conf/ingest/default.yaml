# Validation and normalisation of a recording into the run layout.
check_frames: true   # decode every image (catches truncated files); false checks headers and names only

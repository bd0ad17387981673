# Stage assemble: the hand-object demo in the table frame. Light temporal smoothing only (the paper): the object
# is never forced onto the table and its rotations are not flattened.
object_smoothing_frames: 5   # centred window over valid frames (odd; 1 = off), object translation and rotation
hand_smoothing_frames: 5     # the same for the hand root translation (the articulation is left as estimated)

"""The `contact` section (conf/contact/default.yaml): adaptive contact optimization settings as typed sections.

Defaults are the paper's (appendix "Details of Adaptive Contact Optimization") where it gives them: contact gap
0.5 mm, thenar gap 1.8 mm, whole-hand translation <= 34 mm, local finger displacement <= 15 mm, penetration
push-back <= 8 mm, whole-hand rotation <= 0 deg (off), smoothing window 9, boundary transition 6 frames. The rest
(window distance, region weights, the light-penetration allowance epsilon, sample count, rollback iterations,
per-finger rollback) are this project's.
conf/ is where defaults live; the dataclass defaults mirror it for library users.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class WindowConfig:
    """The active window W: frames with a valid hand and object, the hand near the object, inside the script's
    frame ranges (when given) and inside the padded grasp/move/place stages (when a stage prior is given)."""

    max_distance: float = 0.04        # metres: the thumb pulp and the nearest other pad (median signed distance) within this
    stage_padding: int = 6            # frames added before/after each grasp/move/place stage of a prior
    frame_ranges: tuple[float, ...] = ()  # flat [start0, stop0, start1, stop1, ...] (stop exclusive); () = all

    def __post_init__(self) -> None:
        if not self.max_distance > 0:
            raise ValueError(f"window.max_distance must be > 0 metres, got {self.max_distance}")
        if self.stage_padding < 0:
            raise ValueError(f"window.stage_padding must be >= 0 frames, got {self.stage_padding}")
        r = self.frame_ranges
        if len(r) % 2 or any(v != int(v) or v < 0 for v in r) or any(r[i] >= r[i + 1] for i in range(0, len(r), 2)):
            raise ValueError(f"window.frame_ranges must be [start, stop, ...] pairs of frame indices with "
                             f"0 <= start < stop, got {list(r)}")


@dataclass(frozen=True)
class ContactConfig:
    """Adaptive contact optimization. Distances in metres, angles in degrees, windows in frames."""

    enabled: bool = True                  # false: the demo passes unchanged (the paper's ablation); report after==before
    surface_samples: int = 20000          # N_s area-weighted object surface samples (with normals)
    seed: int = 0                         # the samples' random generator seed
    window: WindowConfig = field(default_factory=WindowConfig)
    contact_fraction: float = 0.1         # a region's contact points: this fraction of its vertices nearest the object
    contact_gap: float = 0.0005           # g_k for the thumb pulp and the opposing fingertip
    thenar_gap: float = 0.0018            # g_k for the thenar ("hukou") region
    region_weights: tuple[float, ...] = (1.0, 1.0, 0.5)   # w_k for thumb, opposing finger, thenar
    thenar_max_distance: float = 0.01     # the thenar attracts only when its median distance is below this
    max_translation: float = 0.034        # Delta_max, the whole-hand translation bound
    max_rotation_deg: float = 0.0         # whole-hand rotation bound; 0 = disabled (the paper's default)
    max_finger_offset: float = 0.015      # the local finger displacement bound (|alpha_i delta| <= this)
    finger_iterations: int = 6            # re-measure and re-solve the finger offsets this many times
    smoothing_window: int = 9             # triangular kernel length over an active segment (odd)
    finger_smoothing_window: int = 1      # the same for the local finger offsets; 1: per frame (the paper smooths
                                          # the translation only: articulation error changes frame to frame)
    taper_frames: int = 6                 # boundary transition at each end of an active segment
    penetration_epsilon: float = 0.002    # epsilon: light penetration allowed; deeper points are pushed back
    max_pushback: float = 0.008           # r_max, the penetration push-back bound
    pushback_radius: float = 0.02         # hand points farther than this from the surface are not checked
    rollback_iterations: int = 2          # the whole-hand push-back is re-measured and applied again (total <= r_max)
    finger_rollback: bool = True          # then push penetrating fingers out locally (egoaero.contact.rollback)
    finger_rollback_iterations: int = 3   # rounds of the per-finger push-back
    rollback_alpha_max: float = 0.5       # with finger_rollback, the whole-hand push sees only points with alpha below

    def __post_init__(self) -> None:
        for name in ("finger_iterations", "rollback_iterations", "finger_rollback_iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"contact.{name} must be >= 1, got {getattr(self, name)}")
        positive = ("max_translation", "max_finger_offset", "max_pushback", "pushback_radius", "thenar_max_distance")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 metres, got {getattr(self, name)}")
        for name in ("contact_gap", "thenar_gap", "penetration_epsilon"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 metres, got {getattr(self, name)}")
        if not 0 < self.rollback_alpha_max <= 1:
            raise ValueError(f"rollback_alpha_max must be in (0, 1], got {self.rollback_alpha_max}")
        if not 0 < self.contact_fraction <= 1:
            raise ValueError(f"contact_fraction must be in (0, 1], got {self.contact_fraction}")
        if self.surface_samples < 100:
            raise ValueError(f"surface_samples must be >= 100, got {self.surface_samples}")
        if len(self.region_weights) != 3 or min(self.region_weights) < 0 or sum(self.region_weights) <= 0:
            raise ValueError("region_weights must be 3 non-negative numbers (thumb, opposing, thenar) with a "
                             f"positive sum, got {list(self.region_weights)}")
        if self.max_rotation_deg != 0.0:
            # The paper disables whole-hand rotation by default; only translation is implemented.
            raise ValueError(f"max_rotation_deg must be 0 (whole-hand rotation is not implemented; the paper "
                             f"disables it), got {self.max_rotation_deg}")
        for name in ("smoothing_window", "finger_smoothing_window"):
            if getattr(self, name) < 1 or getattr(self, name) % 2 == 0:
                raise ValueError(f"contact.{name} must be an odd number >= 1, got {getattr(self, name)}")
        if self.taper_frames < 0:
            raise ValueError(f"taper_frames must be >= 0, got {self.taper_frames}")

# blurmatch model defaults (compiled into the binary; `blurmatch config show model`).
# A user's model file overrides these key by key.

# exact: defocus disk convolved with the motion segment (the default);
# paper: the seed's ellipse approximation (Eq. 5).
psf_family: exact
# Number of edge profiles across the circular edge [8, 1024].
edge_directions: 64
# Half length of each edge profile along the edge normal, pixels [2, 200].
profile_half_length_px: 12
# Effects beyond the base model, by name (docs/effects.md):
# response_curve, vignetting, defocus_gradient, gaussian_blur, lens_distortion, exposure_offset.
effects: []
# How motion blur is parameterised: frame (l_px and theta_rad fitted in each frame on their own)
# or exposure (the motion is tied to each frame's exposure time: l_px = speed x exposure).
motion: frame

"""Vision: segment the date, refine its contour, measure Y0, Z0, A0, V0 and its orientation from depth."""

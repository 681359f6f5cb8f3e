"""Pure, vectorised contact and fruit physics in SI units (m, N, Pa, kg, s)."""

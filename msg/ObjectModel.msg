# A slender uniform cylinder standing upright at the tray centre R. SI units.
float64 height                  # m, h
float64 radius                  # m, r
float64 mass                    # kg, m
float64 friction                # static friction coefficient mu with the tray (dimensionless)
float64 pressure_center_offset  # m, r0: largest allowed centre-of-pressure offset, 0 < r0 <= r

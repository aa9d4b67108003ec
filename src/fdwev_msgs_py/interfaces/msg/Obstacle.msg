# A static obstacle projected to the ground and replaced by its circumscribed circle.
string id
# Centre in the map frame [m].
float64 x_m
float64 y_m
# Circle radius (not inflated) [m].
float64 radius_m

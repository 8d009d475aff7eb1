# A straight line to follow, from A to B, on the WGS-84 ellipsoid.
uint32 id
float64 start_latitude_deg
float64 start_longitude_deg
float64 end_latitude_deg
float64 end_longitude_deg

# One steady-state field measurement: an operating point held long enough for the means to
# settle, and the means measured over that time. Field data and twin results are compared
# through this message (bags crate).
#
# Units are SI except speed (km/h, as field reports give it) and power (kW).
# A value that was not measured is NaN.

# stamp: start of the steady-state window (zero when the source gives no time).
# frame_id: unused, leave empty.
std_msgs/Header header

# Where the observation comes from, e.g. a publication, a field-trial log file or "twin".
string source

# Run or treatment within the source, e.g. "plot 3, repetition 2".
string label

# Operating point.
float64 frequency_hz  # vibration frequency, Hz; 0 = vibration off
float64 speed_kmh     # forward speed, km/h
string soil           # soil profile name or description, e.g. "sandy_loam"
float64 depth_m       # working depth of the shovel tip below the soil surface, m

# Measured steady-state means.
float64 draught_n         # mean draught force, N; positive = resisting forward motion
float64 drawbar_power_kw  # mean drawbar power, kW

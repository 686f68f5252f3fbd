# Vibration setpoint for the shovel drive, on plc/cmd/vibration.
# The PLC ramps the drive to the new frequency; plc/status reports the progress.

# Value of frequency_hz that switches the vibration off, Hz.
float64 FREQUENCY_OFF_HZ=0.0

# stamp: simulated (ROS) time at which the setpoint was issued.
# frame_id: unused, leave empty.
std_msgs/Header header

# Vibration frequency setpoint, Hz; FREQUENCY_OFF_HZ (0) = vibration off.
# Must be finite and >= 0; the PLC rejects other values.
float64 frequency_hz

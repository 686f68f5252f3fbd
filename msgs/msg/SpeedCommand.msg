# Forward-speed setpoint for the harvester, on plc/cmd/speed.

# stamp: simulated (ROS) time at which the setpoint was issued.
# frame_id: unused, leave empty.
std_msgs/Header header

# Forward speed setpoint, km/h (the PLC's unit, not REP 103 m/s); 0 = stop; positive = forward.
# Must be finite; the PLC rejects other values.
float64 speed_kmh

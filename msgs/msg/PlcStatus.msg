# Status of the harvester PLC, once per PLC cycle (100 ms), on plc/status.
#
# The values are the PLC's own quantities in the PLC's units (forward speed in km/h, as on
# its display and CAN frames), not REP 103 SI; the SI view of the draught is tool/wrench.
# A value the PLC does not have (sensor not fitted or faulty) is NaN.

# Values of vibration_state.
uint8 VIBRATION_OFF=0      # drive stopped
uint8 VIBRATION_RAMPING=1  # drive accelerating or braking towards the setpoint
uint8 VIBRATION_ON=2       # drive running at the setpoint
uint8 VIBRATION_FAULT=3    # drive fault: the PLC has stopped the vibration

# stamp: simulated (ROS) time of the PLC cycle that produced these values.
# frame_id: frame of the draught measurement, e.g. "hitch_link".
std_msgs/Header header

# PLC cycle counter, +1 per published status, wraps from 4294967295 to 0.
# A gap means lost status messages.
uint32 sequence_number

# Horizontal draught force, N; positive = resisting forward motion.
float64 draught_force_n

# Measured vibration frequency of the shovel drive, Hz; 0 when the vibration is off.
float64 vibration_frequency_hz

# Measured vibration amplitude at the shovel tip, m (half of peak to peak).
float64 vibration_amplitude_m

# Measured forward speed of the harvester, km/h; positive = forward.
float64 forward_speed_kmh

# Working depth of the shovel tip below the soil surface, m; positive = below the surface.
float64 working_depth_m

# Setpoints the PLC is holding (last accepted plc/cmd/vibration and plc/cmd/speed).
float64 vibration_frequency_setpoint_hz  # Hz, 0 = vibration off
float64 forward_speed_setpoint_kmh       # km/h

# State of the vibration drive: one of the VIBRATION_* constants.
uint8 vibration_state

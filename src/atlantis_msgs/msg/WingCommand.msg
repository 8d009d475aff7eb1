# Wing sail command from the GNC computer to the wing module (DBC WingCommand, id 0x210).
std_msgs/Header header
uint8 MODE_TRIM = 0             # self-trimming: the tail trims the wing to the apparent wind (normal sailing)
uint8 MODE_FEATHER = 1          # feathered: the wing weathercocks at zero angle of attack, no thrust (mission end, failsafe)
uint8 mode
string reason                   # why this mode (the failsafe or phase that asked for it)

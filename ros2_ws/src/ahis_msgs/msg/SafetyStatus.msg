# Safety monitor output: monitored quantities vs the rig limits (RIG.md §5, §6).
uint8 OK = 0
uint8 WARN = 1
uint8 TRIP = 2
std_msgs/Header header
uint8 level
bool tripped                          # latched until the reset service is called
string trip_reason                    # which quantity, value and limit, or which watchdog
builtin_interfaces/Time trip_stamp
string[] names                        # monitored quantity names (ahis_common.limits order)
string[] units                        # their SI units
float64[] values                      # latest absolute values
float64[] peaks                       # peak absolute values since the last reset / run start
float64[] warn_levels
float64[] trip_levels                 # the monitor's trip_fraction of each limit (writable at run time)
float64[] limits

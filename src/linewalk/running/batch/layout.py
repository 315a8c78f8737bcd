"""The kernel's arrays: the index of each field in a scenario's parameter row (``P_``), its
state row (``X_``), a span's energy terms (``E_``, the order of
:class:`~linewalk.running.plant.records.EnergyFlows`) and its other per-span figures (``S_``), a
segment of the envelope (``V_``) and of a span of the line (``L_``), and the codes of modes,
bindings, safety states and events."""

from __future__ import annotations

P_F_K = 0
P_F_RREF = 1
P_F_TREF = 2
P_F_ALPHA = 3
P_F_L = 4
P_F_TF = 5
P_F_TWMAX = 6
P_F_R1 = 7
P_F_R2 = 8
P_F_CW = 9
P_F_CS = 10
P_R_K = 11
P_R_RREF = 12
P_R_TREF = 13
P_R_ALPHA = 14
P_R_L = 15
P_R_TF = 16
P_R_TWMAX = 17
P_R_R1 = 18
P_R_R2 = 19
P_R_CW = 20
P_R_CS = 21
P_G_RATIO = 22
P_G_EFF = 23
P_G_BACK = 24
P_MASS = 25
P_WHEEL_R = 26
P_M_EFF = 27
P_W_PER_V = 28
P_K_DRAG = 29
P_DRAG_AREA = 30
P_RHO = 31
P_ROLLING = 32
P_WHEELBASE = 33
P_COM_BELOW = 34
P_AUX_W = 35
P_DESCENT_V = 36
P_SERVO_V = 37
P_MAX_V = 38
P_ENC_MAX = 39
P_CLAMP_V = 40
P_B_CELLS = 41
P_B_VE = 42
P_B_VF = 43
P_B_RS = 44
P_B_CAP = 45
P_B_SOC0 = 46
P_B_SOCMIN = 47
P_B_SOCMAX = 48
P_B_ICHG = 49
P_C_VD = 50
P_C_RC = 51
P_C_IMAX = 52
P_C_EFF = 53
P_A_TAU = 54
P_A_IMAX = 55
P_A_EFF = 56
P_A_REGEN = 57
P_Z_R = 58
P_Z_FPWM = 59
P_Z_MAXDUTY = 60
P_S_TAU = 61
P_S_PERIOD = 62
P_S_RES = 63
P_FLANGE_STOP = 64
P_FLANGE_RESUME = 65
P_WIND_STOP = 66
P_WIND_RESUME = 67
P_SP_TOL = 68
P_SP_PREVIEW = 69
P_SP_UNPL_HOLD = 70
P_SP_STALL = 71
P_SP_PROGRESS = 72
P_SP_STOP_PROGRESS = 73
P_SP_RES_FACTOR = 74
P_SP_RES_HOLD = 75
P_PA_LIMIT = 76
P_PA_RELEASE = 77
P_PA_RATE = 78
P_STRATEGY = 79
P_AMBIENT = 80
P_T0 = 81
P_H = 82
P_MAX_STEPS = 83
P_BUDGET = 84
P_TOTAL_M = 85
P_RATED_F = 86
P_RATED_R = 87
P_BM_TAU = 88
P_RUNAWAY_F = 89
P_RUNAWAY_R = 90
P_MS_WINDOW = 91
P_N_SPANS = 92
P_N_SEG = 93
#: the brake resistor's node (core/models/brake_resistor.py) and the temperature at which the
#: kernel hands a run back (the supervisor's resistor guard is not in the kernel)
P_ZR_RTH = 94
P_ZR_C = 95
P_ZR_HANDBACK = 96
P_SP_BOUND_MARGIN = 97
P_SP_PREVIEW_HEAT = 98
P_SIZE = 99

X_T = 0
X_STEPS = 1
X_POS = 2
X_V = 3
X_CLAMPED = 4
X_TWF = 5
X_TSF = 6
X_TWR = 7
X_TSR = 8
X_SOC = 9
X_LAGF = 10
X_LAGR = 11
X_SAMPF = 12
X_SAMPR = 13
X_SAMPTF = 14
X_SAMPTR = 15
X_NEXT_SAMPLE = 16
X_NOISE_I = 17
X_LAST_VOLT = 18
X_GEO_SPAN = 19
X_GEO_ELEV = 20
X_GEO_SLOPE = 21
X_LAST_IF = 22
X_LAST_IR = 23
X_LAST_RMSF = 24
X_LAST_RMSR = 25
X_LAST_MODE = 26
X_LAST_SPAN = 27
X_DRIVE_LIMITED = 28
X_PENDING_J = 29
X_EST_WF = 30
X_EST_WR = 31
X_EST_FF = 32
X_EST_FR = 33
X_FLANGE_F = 34
X_FLANGE_R = 35
X_SAFETY = 36
X_SAFETY_REASON = 37
X_BRAKING = 38
X_STARTING = 39
X_DIST = 40
X_LB_SET = 41
X_LB_V = 42
X_LB_SLOPE = 43
X_LB_I = 44
X_LB_U = 45
X_PP_SHARE = 46
X_PP_BALANCING = 47
X_ESC = 48
X_UNPL = 49
X_UNPL_UNTIL = 50
X_SPEED_PREV = 51
X_BRAKING_STEPS = 52
X_W_FURTHEST = 53
X_W_RUNNING = 54
X_W_LAST_STOP = 55
X_W_LAST_FULL = 56
X_W_THERMAL = 57
X_THERMAL_PREV = 58
X_TW_SAFETY_PREV = 59
X_TW_VPREV = 60
X_TW_BRAKING_STEPS = 61
X_E_SHORT = 62
X_E_DRIVE = 63
X_E_OVER = 64
X_E_TWF = 65
X_E_ENCF = 66
X_E_RUNF = 67
X_E_TWR = 68
X_E_ENCR = 69
X_E_RUNR = 70
X_E_FULL = 71
X_MS_F = 72
X_MS_R = 73
X_STALL_S = 74
X_STATUS = 75
X_N_EVENTS = 76
X_PEAK_TWF = 77
X_PEAK_TWR = 78
X_PEAK_TSF = 79
X_PEAK_TSR = 80
X_MAX_DIFF = 81
X_RECOVERED = 82
#: answers kept so that the loop does not compute the same thing twice (the same numbers):
#: the envelope segment last found, the two last geometry queries (position, span, elevation,
#: slope, horizontal)
X_ENV_K = 83
X_GM0_Q = 84
X_GM0_SPAN = 85
X_GM0_ELEV = 86
X_GM0_SLOPE = 87
X_GM0_HOR = 88
X_GM1_Q = 89
X_GM1_SPAN = 90
X_GM1_ELEV = 91
X_GM1_SLOPE = 92
X_GM1_HOR = 93
#: energy the robot's weight stores in a loaded wire now [J] (SimulatedPlant._wire_j)
X_WIRE_J = 94
#: the brake resistor's temperature and its peak over the run [°C]
X_TBR = 95
X_PEAK_TBR = 96
#: the supervisor's bound on the windings at its last guard [°C] (Supervisor.winding_bound_c)
X_BOUND = 97
#: the bound held while the preview holds a stretch needing powered braking at the limit
X_HELD_BOUND = 98
X_SIZE = 99

#: the energy terms of a step or a span, in the order of EnergyFlows' fields
E_POTENTIAL_RELEASED = 0
E_KINETIC_RELEASED = 1
E_BATTERY_DISCHARGED = 2
E_ROLLING_J = 3
E_DRAG_J = 4
E_GEAR_LOSS = 5
E_NO_LOAD_LOSS = 6
E_COPPER_FRONT = 7
E_COPPER_REAR = 8
E_BRAKE_RESISTOR = 9
E_SNUBBER = 10
E_CONVERTER_LOSS = 11
E_AMPLIFIER_LOSS = 12
E_BATTERY_INTERNAL = 13
E_AUXILIARY = 14
E_CLAMP_J = 15
E_POTENTIAL_GAINED = 16
E_BATTERY_STORED = 17
E_WIRE_STORED = 18
E_SIZE = 19
S_RECOVERED = 19
S_PEAK_TWF = 20
S_PEAK_TWR = 21
S_PEAK_TSF = 22
S_PEAK_TSR = 23
S_MAX_DIFF = 24
S_TIME = 25
S_SIZE = 26

V_START = 0
V_END = 1
V_MEANS = 2
V_SPEED = 3
V_BRAKING = 4
V_RETURN_J = 5
V_SPAN = 6
V_POWERED_FROM = 7
V_UNPOWERED_MEANS = 8
V_SIZE = 9

L_START_ARC = 0
L_START_ELEV = 1
L_VERTEX_X = 2
L_C = 3
L_HORIZONTAL = 4
L_START_HORIZONTAL = 5
#: the line's model, on every span's row: 1 loaded (the wire bends under the robot: the
#: geometry, wheel slopes and wire energy from the loaded table, linewalk.core.line.loaded.lookup),
#: 0 the ledger's catenary; and half the wheelbase the loaded table was built for [m]
L_LOADED = 6
L_HALF_WHEELBASE = 7
#: on the first span's row of a loaded line: where the loaded table starts in the line's array
#: read flat (after its spans' rows)
L_TABLE = 8
L_SIZE = 9

#: linewalk.core.interface.MODE_CODES
MODE_BRAKE = 0
MODE_SERVO = 1
MODE_HOLD = 2

#: safety states (linewalk.running.sim.record.SAFETY_CODES)
SAFETY_RUN = 0
SAFETY_STOPPING = 1
SAFETY_HOLDING = 2
#: X_SAFETY_REASON: why the last thermal stop began (SafetySupervisor.reason)
STOP_FLANGE = 1.0
STOP_WINDING = 2.0

#: the bindings the loop tells apart (linewalk.core.vocabulary.Binding)
B_NONE = 0
B_FRONT_LIMIT = 1
B_REAR_DUTY_MAX = 2
B_REAR_RATED_CURRENT = 3
B_CAPACITY_SHORTFALL = 4
B_ACCELERATING = 5
B_THERMAL_STOP = 6
B_SERVO_START = 7
B_POWERED_BRAKING = 8
B_ABOVE_RATING = 9
B_TEMPERATURE_DIFFERENCE = 10

#: strategies
STRATEGY_SERVO = 0
STRATEGY_BASELINE = 1
STRATEGY_PAPER = 2

#: why a run left the kernel (X_STATUS): 0 running, 1 ended; the others hand it to the reference
STATUS_RUNNING = 0
STATUS_ENDED = 1
STATUS_HALT = 2
STATUS_BATTERY_RESERVE = 3
STATUS_BUDGET = 4
STATUS_EVENTS = 5
STATUS_NOT_FINITE = 6
STATUS_RESISTOR = 7

#: event codes: the index of the kind in linewalk.core.vocabulary.RUN_EVENT_KINDS (a test pins them)
EV_THERMAL_STOP = 0
EV_THERMAL_RESUME = 1
EV_ABOVE_RATING = 2
EV_POWERED_BRAKING = 3
EV_BRAKING_CAPACITY_SHORTFALL = 6
EV_DRIVE_CAPACITY_SHORTFALL = 7
EV_OVERSPEED = 8
EV_WINDING_LIMIT_EXCEEDED = 9
EV_ENCODER_LIMIT_EXCEEDED = 10
EV_THERMAL_RUNAWAY = 11
EV_BATTERY_FULL = 12
EV_BATTERY_EMPTY = 13
EV_STALLED = 14
EV_TIMEOUT = 15
EV_MISSION_COMPLETE = 16
#: an event row: time [s], code, position [m], span index, then three values of the state
#: when it was emitted that its detail text needs (kernel_loop.emit: which, by code;
#: batch.engine builds the text from them with linewalk.core.event_details)
EVENT_FIELDS = 7
#: the first of the three values in an event row
EVENT_VALUES = 4

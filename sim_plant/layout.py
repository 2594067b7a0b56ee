"""Index maps for the plant's plain arrays (state vector, parameter vector).

The numba kernels take flat float64 arrays; these module-level integer
constants are frozen into the compiled code, so naming an index costs nothing.

State vector ``x`` (SI units, deviations from the nominal operating point, the
δ-variables of paper 000 eq. 2.16-2.25):
    0..4   pose          X, theta, Z, phi, psi        (m, rad)
    5..9   pose rates    dX, dtheta, dZ, dphi, dpsi  (m/s, rad/s)
    10..14 coil currents I1, I2, IA, IC, ID           (A)  paper 000 §II-B
    15..19 sensor outputs h1..h5 after the 3.3 kHz front end (m), paper 001 eq. 13
"""

# the names and order of the DOFs, coils and sensors (hal.stage_names)
from hal.stage_names import (  # noqa: F401  (re-used by the physics through this module)
    COIL_NAMES,
    DOF_NAMES,
    I1,
    I2,
    IA,
    IC,
    ID,
    N_COIL,
    N_DOF,
    N_SENSOR,
    PHI,
    PSI,
    THETA,
    X,
    Z,
)

VEL = 5            # offset of the pose rates
CUR = 10           # offset of the coil currents
SENS = 15          # offset of the sensor front-end states
N_STATE = 20


# magnets A, B, C, D (paper 000 eq. 2.22): body x, body y, stabilizer channel, levitator channel
MAGNET_NAMES = ("A", "B", "C", "D")

# ---- parameter vector p (all SI) ----------------------------------------------
P_MASS            =  0   # kg, carrier + payload
P_CARRIER_MASS    =  1   # kg
P_IX              =  2   # kg m^2, about body x (pitch psi)
P_IY              =  3   # kg m^2, about body y (roll phi)
P_IZ              =  4   # kg m^2, about Z (yaw theta)
P_GRAVITY         =  5   # m/s^2
P_DIPOLE          =  6   # A m^2, u_z = Br V / mu0 of one NdFeB magnet (Assumption D)
P_A               =  7   # m, magnet y position (eq. 2.22)
P_B1              =  8   # m, inner magnet x position
P_B2              =  9   # m, outer magnet x position
P_X0              = 10   # m, levitator lumped wire half-spacing (Table I)
P_Z0              = 11   # m, levitator lumped wire depth (Table I, printed y0)
P_XP              = 12   # m, rubber-magnet equivalent wire half-spacing
P_ZP              = 13   # m, rubber-magnet equivalent wire depth (Table I, printed yp)
P_XS              = 14   # m, stabilizer lumped wire offset
P_RUBBER_CURRENT  = 15   # A, equivalent current of one rubber magnet (Assumption B)
P_LEV_TURNS       = 16   # turns per levitator coil
P_STAB_TURNS      = 17   # turns per stabilizer wire bundle
P_AMP_GAIN        = 18   # V/V, K_A of paper 001 eq. 8-9
P_AMP_CLAMP       = 19   # V, amplifier input clamp (paper 001 §4)
P_EDDY_DAMPING    = 20   # N s/m per magnet, vertical
P_BACK_EMF        = 21   # 1.0 to include motional EMF in the coil circuits
P_STOP_LATERAL    = 22   # m, lateral clearance of each magnet to its stop
P_STOP_VERTICAL   = 23   # m, vertical clearance of each magnet to its stops
P_STOP_STIFFNESS  = 24   # N/m, contact stiffness of a stop
P_STOP_DAMPING    = 25   # N s/m, contact damping of a stop
P_SENSOR_AS       = 26   # m, sensor x position (paper 001 eq. 11)
P_SENSOR_BS       = 27   # m, sensor y position (paper 001 eq. 11)
P_SENSOR_TAU      = 28   # s, sensor front-end time constant 1/(2 pi f_bw)
P_FLOOR_AMP_X     = 29   # m, floor vibration amplitude along X
P_FLOOR_AMP_Z     = 30   # m, floor vibration amplitude along Z
P_FLOOR_FREQ      = 31   # Hz, floor vibration frequency
P_R             = 32   # 5 nominal coil resistances (ohm), channel order I1, I2, IA, IC, ID
P_L             = 37   # 5 coil inductances (H)
P_RDRIFT        = 42   # 5 resistance drift rates (1/s), set by scenario events
P_RDRIFT_T0     = 47   # 5 drift start times (s)
P_SENSOR_GAIN   = 52   # V/m, gap sensor sensitivity (0-2 mm -> 0-2 V: 1000 V/m)
P_SENSOR_GAP0   = 53   # m, gap at the nominal operating point
P_SENSOR_RANGE  = 54   # m, measuring range; the output saturates outside 0..range
P_SENSOR_NOISE  = 55   # m rms, gap sensor noise
P_CURMON_GAIN   = 56   # V/A, current monitor sensitivity
P_CURMON_NOISE  = 57   # A rms, current monitor noise
P_SENSOR_OFFSET = 58   # 5 calibration offsets (m): neutral-point mismatch, paper 000 Fig. 12
P_CARD_HANG     = 63   # s of wall time the simulated card stops answering for (scenario 'card_hang')
P_SENSOR_FAULT  = 64   # 5 sensor fault kinds: 0 none, 1 stuck, 2 dropout (0 V), 3 noise burst
P_SENSOR_FVAL   = 69   # 5 fault values (noise burst: extra rms, m)
P_SENSOR_FEND   = 74   # 5 times (s) the sensor faults end
P_SENSOR_HELD   = 79   # 5 outputs (V) a stuck sensor holds
P_COIL_OPEN_END = 84   # 5 times (s) until which a coil is open-circuit (-1: never)
P_AMP_LIMIT     = 89   # 5 amplifier output limits (V, at the input side) while saturated
P_AMP_LIMIT_END = 94   # 5 times (s) the amplifier saturation ends
P_ADC_GLITCH    = 99   # 3: channel, code offset, samples left
N_PARAM         = 102

"""Every MAVLink number the project uses, named once.

The values are those of pymavlink's generated ``common`` dialect (common.xml); this
module writes them out instead of importing them so that the pure packages (mission,
safety) can name a result code or a frame without importing pymavlink, which only
:mod:`asr_autopilot.io` does. ``tests/unit/test_mavlink_numbers.py`` checks every member
against pymavlink's own enum of the name given in :data:`PYMAVLINK_PREFIX`, so a number
typed wrong here fails a test instead of confusing a ground station.

:class:`CustomMode` is the one exception: HEARTBEAT.custom_mode is the autopilot's own
numbering, so it has no pymavlink counterpart.
"""

from __future__ import annotations

import enum
from types import MappingProxyType


class MavType(enum.IntEnum):
    """MAV_TYPE: what a system is (HEARTBEAT.type)."""

    GCS = 6
    SUBMARINE = 12


class MavAutopilot(enum.IntEnum):
    """MAV_AUTOPILOT: which autopilot a system runs (HEARTBEAT.autopilot)."""

    GENERIC = 0
    INVALID = 8


class MavState(enum.IntEnum):
    """MAV_STATE: HEARTBEAT.system_status."""

    BOOT = 1
    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5
    POWEROFF = 7


class ModeFlag(enum.IntFlag):
    """MAV_MODE_FLAG: the bits of HEARTBEAT.base_mode."""

    CUSTOM_MODE_ENABLED = 1
    AUTO_ENABLED = 4
    GUIDED_ENABLED = 8
    STABILIZE_ENABLED = 16
    MANUAL_INPUT_ENABLED = 64
    SAFETY_ARMED = 128


class CustomMode(enum.IntEnum):
    """HEARTBEAT.custom_mode of each mode (and MAV_CMD_DO_SET_MODE param2): our own."""

    STANDBY = 0
    HOLD = 1
    MISSION = 2
    TRACK = 3
    MANUAL = 4
    GUIDED = 5
    RTL = 6


class StandardMode(enum.IntEnum):
    """MAV_STANDARD_MODE (development.xml): the modes every ground station knows."""

    NON_STANDARD = 0
    POSITION_HOLD = 1
    SAFE_RECOVERY = 5
    MISSION = 6


class ModeProperty(enum.IntFlag):
    """MAV_MODE_PROPERTY (development.xml): AVAILABLE_MODES.properties."""

    ADVANCED = 1
    NOT_USER_SELECTABLE = 2


class Px4MainMode(enum.IntEnum):
    """PX4's main modes, custom_mode bits 16-23: what libraries made for PX4 send a
    generic autopilot in MAV_CMD_DO_SET_MODE (PX4's px4_custom_mode.h; not MAVLink's)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4AutoMode(enum.IntEnum):
    """PX4's AUTO sub-modes, custom_mode bits 24-31 (px4_custom_mode.h)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class RepositionFlag(enum.IntFlag):
    """MAV_DO_REPOSITION_FLAGS: MAV_CMD_DO_REPOSITION's param2."""

    CHANGE_MODE = 1


class ProtocolCapability(enum.IntFlag):
    """MAV_PROTOCOL_CAPABILITY: AUTOPILOT_VERSION.capabilities."""

    PARAM_FLOAT = 2
    MISSION_INT = 4
    COMMAND_INT = 8
    MAVLINK2 = 8192
    MISSION_FENCE = 16384
    PARAM_ENCODE_C_CAST = 131072


class SysStatusSensor(enum.IntFlag):
    """MAV_SYS_STATUS_SENSOR: the sensor bits of SYS_STATUS."""

    SENSOR_3D_GYRO = 1
    SENSOR_3D_ACCEL = 2
    SENSOR_3D_MAG = 4
    SENSOR_ABSOLUTE_PRESSURE = 8
    SENSOR_GPS = 32
    SENSOR_MOTOR_OUTPUTS = 32768
    AHRS = 2097152
    SENSOR_BATTERY = 33554432
    PREARM_CHECK = 268435456


class MavLandedState(enum.IntEnum):
    """MAV_LANDED_STATE: EXTENDED_SYS_STATE.landed_state (what this autopilot says of
    itself: see :func:`asr_autopilot.io.telemetry.extended_sys_state`)."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2


class MavVtolState(enum.IntEnum):
    """MAV_VTOL_STATE: EXTENDED_SYS_STATE.vtol_state (a submarine is no VTOL)."""

    UNDEFINED = 0


class MavBatteryFunction(enum.IntEnum):
    """MAV_BATTERY_FUNCTION: BATTERY_STATUS.battery_function."""

    UNKNOWN = 0


class MavBatteryType(enum.IntEnum):
    """MAV_BATTERY_TYPE: BATTERY_STATUS.type (the chemistry)."""

    UNKNOWN = 0


class MavBatteryChargeState(enum.IntEnum):
    """MAV_BATTERY_CHARGE_STATE: BATTERY_STATUS.charge_state."""

    UNDEFINED = 0
    OK = 1
    CRITICAL = 3


class MavBatteryMode(enum.IntEnum):
    """MAV_BATTERY_MODE: BATTERY_STATUS.mode."""

    UNKNOWN = 0


class MavResult(enum.IntEnum):
    """MAV_RESULT: the result of a COMMAND_LONG / COMMAND_INT in COMMAND_ACK."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6
    COMMAND_LONG_ONLY = 7
    COMMAND_INT_ONLY = 8
    COMMAND_UNSUPPORTED_MAV_FRAME = 9


class Severity(enum.IntEnum):
    """MAV_SEVERITY of a STATUSTEXT."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class MavCmd(enum.IntEnum):
    """MAV_CMD: the commands sent or answered as COMMAND_LONG / COMMAND_INT."""

    NAV_RETURN_TO_LAUNCH = 20
    DO_SET_MODE = 176
    DO_REPOSITION = 192
    DO_PAUSE_CONTINUE = 193
    DO_SET_STANDARD_MODE = 262
    DO_SET_MISSION_CURRENT = 224
    MISSION_START = 300
    COMPONENT_ARM_DISARM = 400
    GET_HOME_POSITION = 410
    SET_MESSAGE_INTERVAL = 511
    REQUEST_MESSAGE = 512
    REQUEST_AUTOPILOT_CAPABILITIES = 520


class MissionCommand(enum.IntEnum):
    """MAV_CMD: the commands the autopilot flies as mission items."""

    NAV_WAYPOINT = 16
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_DELAY = 93
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178


class FenceCommand(enum.IntEnum):
    """MAV_CMD: the items of a geofence (MAV_MISSION_TYPE_FENCE)."""

    NAV_FENCE_RETURN_POINT = 5000
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004


class MavFrame(enum.IntEnum):
    """MAV_FRAME values (common.xml) but the reserved 13-19.

    What x and y of MISSION_ITEM_INT / COMMAND_INT mean in each:
    :mod:`asr_autopilot.mission.wire`; which frames a mission may use:
    :data:`asr_autopilot.mission.items.MISSION_FRAMES`.
    """

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    LOCAL_OFFSET_NED = 7
    BODY_NED = 8
    BODY_OFFSET_NED = 9
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11
    BODY_FRD = 12
    LOCAL_FRD = 20
    LOCAL_FLU = 21


class MissionType(enum.IntEnum):
    """MAV_MISSION_TYPE."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


class MissionResult(enum.IntEnum):
    """MAV_MISSION_RESULT: the type field of MISSION_ACK."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class ParamType(enum.IntEnum):
    """MAV_PARAM_TYPE of a PARAM_VALUE / PARAM_SET."""

    INT32 = 6
    REAL32 = 9


class FirmwareVersionType(enum.IntEnum):
    """FIRMWARE_VERSION_TYPE: the last byte of AUTOPILOT_VERSION.flight_sw_version."""

    DEV = 0
    ALPHA = 64
    BETA = 128
    RC = 192
    OFFICIAL = 255


class Component(enum.IntEnum):
    """MAV_COMPONENT: the component ids the project speaks as or to."""

    ALL = 0
    AUTOPILOT1 = 1
    MISSIONPLANNER = 190


class MessageId(enum.IntEnum):
    """MAVLINK_MSG_ID: messages named by number (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE)."""

    HEARTBEAT = 0
    SYS_STATUS = 1
    GPS_RAW_INT = 24
    SCALED_IMU = 26
    SCALED_PRESSURE = 29
    ATTITUDE = 30
    LOCAL_POSITION_NED = 32
    GLOBAL_POSITION_INT = 33
    SERVO_OUTPUT_RAW = 36
    NAV_CONTROLLER_OUTPUT = 62
    VFR_HUD = 74
    SIM_STATE = 108
    SCALED_PRESSURE2 = 137
    SCALED_PRESSURE3 = 143
    BATTERY_STATUS = 147
    AUTOPILOT_VERSION = 148
    MANUAL_CONTROL = 69
    HOME_POSITION = 242
    EXTENDED_SYS_STATE = 245
    AVAILABLE_MODES = 435
    CURRENT_MODE = 436
    AVAILABLE_MODES_MONITOR = 437


#: Channels RC_CHANNELS_OVERRIDE carries (MAVLink 2: chan1_raw .. chan18_raw).
RC_OVERRIDE_CHANNELS = 18
#: Longest STATUSTEXT.text, characters.
STATUSTEXT_MAX_CHARS = 50
#: Longest PARAM_VALUE.param_id, characters.
PARAM_ID_MAX_LEN = 16
#: Cells in BATTERY_STATUS.voltages (cells 11-14 are voltages_ext's).
BATTERY_STATUS_CELLS = 10
#: Cells in BATTERY_STATUS.voltages_ext.
BATTERY_STATUS_EXT_CELLS = 4

#: Members of common.xml that pymavlink's generated dialect (2.4.50) does not have yet:
#: their values are common.xml's, checked against pymavlink once it has them.
NOT_IN_PYMAVLINK: frozenset[enum.Enum] = frozenset(
    {MavResult.CANCELLED, MavResult.COMMAND_UNSUPPORTED_MAV_FRAME}
)

#: Enums (and messages) of development.xml, not yet in common.xml: checked against
#: pymavlink's development dialect.
IN_DEVELOPMENT: frozenset[type[enum.Enum]] = frozenset({StandardMode, ModeProperty})
#: Members of common enums whose number is development.xml's (the standard modes' messages).
MEMBERS_IN_DEVELOPMENT: frozenset[enum.Enum] = frozenset(
    {MessageId.AVAILABLE_MODES, MessageId.CURRENT_MODE, MessageId.AVAILABLE_MODES_MONITOR}
)

#: The name prefix of each enum's members in pymavlink's common dialect (None: ours).
PYMAVLINK_PREFIX: MappingProxyType[type[enum.Enum], str | None] = MappingProxyType(
    {
        MavType: "MAV_TYPE_",
        FirmwareVersionType: "FIRMWARE_VERSION_TYPE_",
        MavAutopilot: "MAV_AUTOPILOT_",
        MavState: "MAV_STATE_",
        ModeFlag: "MAV_MODE_FLAG_",
        CustomMode: None,
        StandardMode: "MAV_STANDARD_MODE_",
        ModeProperty: "MAV_MODE_PROPERTY_",
        RepositionFlag: "MAV_DO_REPOSITION_FLAGS_",
        Px4MainMode: None,
        Px4AutoMode: None,
        ProtocolCapability: "MAV_PROTOCOL_CAPABILITY_",
        SysStatusSensor: "MAV_SYS_STATUS_",
        MavLandedState: "MAV_LANDED_STATE_",
        MavVtolState: "MAV_VTOL_STATE_",
        MavBatteryFunction: "MAV_BATTERY_FUNCTION_",
        MavBatteryType: "MAV_BATTERY_TYPE_",
        MavBatteryChargeState: "MAV_BATTERY_CHARGE_STATE_",
        MavBatteryMode: "MAV_BATTERY_MODE_",
        MavResult: "MAV_RESULT_",
        Severity: "MAV_SEVERITY_",
        MavCmd: "MAV_CMD_",
        MissionCommand: "MAV_CMD_",
        FenceCommand: "MAV_CMD_",
        MavFrame: "MAV_FRAME_",
        MissionType: "MAV_MISSION_TYPE_",
        MissionResult: "MAV_MISSION_",
        ParamType: "MAV_PARAM_TYPE_",
        Component: "MAV_COMP_ID_",
        MessageId: "MAVLINK_MSG_ID_",
    }
)

"""The MAVLink message handlers: one function per incoming message id in :data:`HANDLERS`, each taking the vehicle's
face (:class:`sitl.mavlink.face.VehicleFace`), the peer it came from and the message. Commands (COMMAND_LONG,
COMMAND_INT) are converted once into a :class:`~sitl.mavlink.command_request.CommandRequest` and run by
:mod:`sitl.mavlink.commands`; the mission protocol is :mod:`sitl.mavlink.missions`, FTP :mod:`sitl.mavlink.ftp`,
parameters :mod:`sitl.mavlink.params`, the logs :mod:`sitl.mavlink.storage`. No control law and no socket here.
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink import commands, ftp
from sitl.mavlink.command_request import CommandRequest, Location
from sitl.mavlink.face import VehicleFace, datum_of
from sitl.mavlink.guided_targets import on_set_position_target_global_int, on_set_position_target_local_ned
from sitl.mavlink.link import Peer
from sitl.mavlink.logs import LOG_DATA_BYTES
from sitl.mavlink.missions import MissionProtocol, item_from_message, reply_message
from sitl.mavlink.params import param_name
from sitl.mavlink.telemetry import DATA_STREAMS

M = mavlink2


def _send_replies(vehicle: VehicleFace, peer: Peer, replies: list, float_item: bool = False) -> None:
    """MAVLink messages for the mission protocol's replies, to ``peer``; a list the replies report changed is stored
    (acted on, written) first, so that an ACK is only sent for a list in force."""
    if any(protocol.changed for protocol in vehicle.missions.values()):
        vehicle.store_missions()
    for reply in replies:
        vehicle.send(reply_message(reply, float_item), [peer])


def _ack(vehicle: VehicleFace, peer: Peer, message: mavlink2.MAVLink_message, result: int) -> None:
    vehicle.send(
        M.MAVLink_command_ack_message(
            message.command, result, 0, 0, message.get_srcSystem(), message.get_srcComponent()
        ),
        [peer],
    )


def on_command_long(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    command = CommandRequest.from_command_long(m, datum_of(vehicle))
    _ack(vehicle, peer, m, commands.execute(vehicle, peer, command))


def on_command_int(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    command = CommandRequest.from_command_int(m, datum_of(vehicle))
    _ack(vehicle, peer, m, commands.execute(vehicle, peer, command))


def on_set_mode(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if m.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        commands.set_mode(vehicle, int(m.custom_mode))


def on_request_data_stream(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    for message_id in DATA_STREAMS.get(m.req_stream_id, ()):
        off = m.start_stop == 0 or m.req_message_rate == 0
        vehicle.set_interval(peer, message_id, 0.0 if off else 1.0 / m.req_message_rate)


def on_heartbeat(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """Only the heartbeat of SYSID_MYGCS keeps the GCS failsafe away, as ArduPilot's."""
    if m.get_srcSystem() == int(vehicle.parameters["SYSID_MYGCS"]):
        vehicle.heard_gcs()


def on_rc_channels_override(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """RC_CHANNELS_OVERRIDE, only from SYSID_MYGCS (ArduPilot's): the channels it sets (:mod:`autopilot.rc_input`),
    held for RC_OVERRIDE_TIME of wall time."""
    if m.get_srcSystem() == int(vehicle.parameters["SYSID_MYGCS"]):
        vehicle.rc.rc_override([int(getattr(m, f"chan{i}_raw")) for i in range(1, 19)], vehicle.wall_clock())


def on_manual_control(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """MANUAL_CONTROL from SYSID_MYGCS: its axes onto the stick channels (Copter's mapping); it counts as the ground
    station's heartbeat too, as ArduPilot's."""
    if m.get_srcSystem() == int(vehicle.parameters["SYSID_MYGCS"]):
        vehicle.rc.manual_control(int(m.x), int(m.y), int(m.z), int(m.r), vehicle.wall_clock())
        vehicle.heard_gcs()


def on_timesync(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if m.tc1 == 0:
        vehicle.send(M.MAVLink_timesync_message(int(vehicle.time_s * 1e9), m.ts1), [peer])


def on_ping(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if m.target_system == 0:
        vehicle.send(M.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()), [peer])


def on_file_transfer_protocol(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    payload = ftp.reply(bytes(m.payload))
    vehicle.send(
        M.MAVLink_file_transfer_protocol_message(0, m.get_srcSystem(), m.get_srcComponent(), list(payload)), [peer]
    )


def _mission(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> MissionProtocol | None:
    """The protocol of the message's mission type; an unknown type is answered UNSUPPORTED (None)."""
    protocol = vehicle.missions.get(getattr(m, "mission_type", M.MAV_MISSION_TYPE_MISSION))
    if protocol is None:
        vehicle.send(
            M.MAVLink_mission_ack_message(
                m.get_srcSystem(), m.get_srcComponent(), M.MAV_MISSION_UNSUPPORTED, m.mission_type
            ),
            [peer],
        )
    return protocol


def _source(m: mavlink2.MAVLink_message) -> tuple[int, int]:
    return m.get_srcSystem(), m.get_srcComponent()


def on_mission_request_list(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if (protocol := _mission(vehicle, peer, m)) is not None:
        _send_replies(vehicle, peer, protocol.on_request_list(_source(m)))


def on_mission_count(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if (protocol := _mission(vehicle, peer, m)) is not None:
        _send_replies(vehicle, peer, protocol.on_count(_source(m), m.count, vehicle.wall_clock()))


def on_mission_item(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """MISSION_ITEM_INT, and the float MISSION_ITEM that older ground stations send; current = 2 is a GUIDED "go
    there" (MAVProxy's ``guided LAT LON ALT``), answered with MISSION_ACK, as ArduPilot."""
    if m.current == 2 and getattr(m, "mission_type", M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_TYPE_MISSION:
        item = item_from_message(m)
        location = Location.from_int(float(item.x), float(item.y), item.z, item.frame, datum_of(vehicle))
        request = CommandRequest(M.MAV_CMD_DO_REPOSITION, x=item.x, y=item.y, z=item.z, location=location)
        result = commands.answer(vehicle, M.MAV_CMD_DO_REPOSITION, commands.do_reposition(vehicle, peer, request))
        vehicle.send(
            M.MAVLink_mission_ack_message(
                m.get_srcSystem(),
                m.get_srcComponent(),
                M.MAV_MISSION_ACCEPTED if result == M.MAV_RESULT_ACCEPTED else M.MAV_MISSION_ERROR,
                M.MAV_MISSION_TYPE_MISSION,
            ),
            [peer],
        )
        return
    if (protocol := _mission(vehicle, peer, m)) is not None:
        _send_replies(vehicle, peer, protocol.on_item(_source(m), item_from_message(m), vehicle.wall_clock()))


def on_mission_request(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """MISSION_REQUEST_INT → MISSION_ITEM_INT; MISSION_REQUEST → MISSION_ITEM."""
    if (protocol := _mission(vehicle, peer, m)) is not None:
        float_item = m.get_msgId() == M.MAVLINK_MSG_ID_MISSION_REQUEST
        _send_replies(vehicle, peer, protocol.on_request(_source(m), m.seq), float_item)


def on_mission_clear_all(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if (protocol := _mission(vehicle, peer, m)) is not None:
        _send_replies(vehicle, peer, protocol.on_clear_all(_source(m)))


def on_mission_set_current(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """MISSION_SET_CURRENT (deprecated for MAV_CMD_DO_SET_MISSION_CURRENT, served alike): MISSION_CURRENT back."""
    commands.set_mission_current(vehicle, m.seq)
    vehicle.send_now(M.MAVLINK_MSG_ID_MISSION_CURRENT, peer)


def on_param_request_list(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    for index in range(len(vehicle.parameters.values)):
        vehicle.send(vehicle.parameters.param_value(index), [peer])


def on_param_request_read(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    name = param_name(m.param_id)
    index = vehicle.parameters.index_of(name, m.param_index)
    if index is None:
        vehicle.statustext(f"unknown parameter {name!r}", M.MAV_SEVERITY_WARNING)
        return
    vehicle.send(vehicle.parameters.param_value(index), [peer])


def on_param_set(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    name = param_name(m.param_id)
    index = vehicle.parameters.index_of(name)
    if index is None:
        vehicle.statustext(f"unknown parameter {name!r}", M.MAV_SEVERITY_WARNING)
        return
    refusal = vehicle.set_parameter(name, float(m.param_value))
    if refusal is not None:
        vehicle.statustext(refusal.text, M.MAV_SEVERITY_WARNING)
    vehicle.send(vehicle.parameters.param_value(index))  # to every link, as ArduPilot


def on_setup_signing(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """SETUP_SIGNING: the key signs every link from now on (all zeros: signing off), kept beside the --params file so
    that it survives a restart, as ArduPilot keeps it in its storage; no reply, as ArduPilot."""
    key = bytes(m.secret_key)
    vehicle.set_signing_key(None if not any(key) else key, m.initial_timestamp)


def on_log_request_list(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """LOG_ENTRY for each log in [start, end] (one with num_logs 0 when there are none, as ArduPilot)."""
    logs = vehicle.storage.entries()
    last = logs[-1].log_id if logs else 0
    listed = [e for e in logs if m.start <= e.log_id <= m.end]
    for entry in listed:
        vehicle.send(M.MAVLink_log_entry_message(entry.log_id, len(logs), last, entry.time_utc, entry.size), [peer])
    if not listed:
        vehicle.send(M.MAVLink_log_entry_message(0, len(logs), last, 0, 0), [peer])


def on_log_request_data(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if not vehicle.storage.request_data(peer, m.id, m.ofs, m.count):
        vehicle.send(M.MAVLink_log_data_message(m.id, m.ofs, 0, bytes(LOG_DATA_BYTES)), [peer])


def on_log_erase(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if vehicle.storage.erase():
        vehicle.statustext("Logs erased")


def on_log_request_end(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    vehicle.storage.end_download()


def on_set_home_position(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """SET_HOME_POSITION: latitude, longitude [degE7], altitude [mm above mean sea level]."""
    location = Location.from_int(
        float(m.latitude), float(m.longitude), m.altitude * 1e-3, M.MAV_FRAME_GLOBAL_INT, datum_of(vehicle)
    )
    command = CommandRequest(M.MAV_CMD_DO_SET_HOME, location=location)
    if commands.do_set_home(vehicle, peer, command) != M.MAV_RESULT_ACCEPTED:
        vehicle.statustext("SET_HOME_POSITION refused: location out of range", M.MAV_SEVERITY_WARNING)


Handler = Callable[[VehicleFace, Peer, mavlink2.MAVLink_message], None]

#: Incoming message id → handler; anything else is ignored.
HANDLERS: dict[int, Handler] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: on_heartbeat,
    M.MAVLINK_MSG_ID_COMMAND_LONG: on_command_long,
    M.MAVLINK_MSG_ID_COMMAND_INT: on_command_int,
    M.MAVLINK_MSG_ID_SET_MODE: on_set_mode,
    M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: on_request_data_stream,
    M.MAVLINK_MSG_ID_TIMESYNC: on_timesync,
    M.MAVLINK_MSG_ID_PING: on_ping,
    M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: on_file_transfer_protocol,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: on_mission_request_list,
    M.MAVLINK_MSG_ID_MISSION_COUNT: on_mission_count,
    M.MAVLINK_MSG_ID_MISSION_ITEM_INT: on_mission_item,
    M.MAVLINK_MSG_ID_MISSION_ITEM: on_mission_item,
    M.MAVLINK_MSG_ID_SET_HOME_POSITION: on_set_home_position,
    M.MAVLINK_MSG_ID_SETUP_SIGNING: on_setup_signing,
    M.MAVLINK_MSG_ID_LOG_REQUEST_LIST: on_log_request_list,
    M.MAVLINK_MSG_ID_LOG_REQUEST_DATA: on_log_request_data,
    M.MAVLINK_MSG_ID_LOG_ERASE: on_log_erase,
    M.MAVLINK_MSG_ID_LOG_REQUEST_END: on_log_request_end,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_INT: on_mission_request,
    M.MAVLINK_MSG_ID_MISSION_REQUEST: on_mission_request,
    M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: on_mission_clear_all,
    M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: on_mission_set_current,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: on_param_request_list,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: on_param_request_read,
    M.MAVLINK_MSG_ID_PARAM_SET: on_param_set,
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: on_set_position_target_local_ned,
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: on_set_position_target_global_int,
    M.MAVLINK_MSG_ID_RC_CHANNELS_OVERRIDE: on_rc_channels_override,
    M.MAVLINK_MSG_ID_MANUAL_CONTROL: on_manual_control,
}


def dispatch(vehicle: VehicleFace, system_id: int, peer: Peer, message: mavlink2.MAVLink_message) -> None:
    """Hand one incoming message to its handler in :data:`HANDLERS`: only when it is for us (its target system 0 or
    ``system_id``, its target component 0 or 1; 0 is broadcast) and we handle it; anything else is ignored."""
    handler = HANDLERS.get(message.get_msgId())
    if handler is None:
        return
    system = getattr(message, "target_system", system_id)
    component = getattr(message, "target_component", 0)
    if getattr(message, "target", system_id) != system_id:  # MANUAL_CONTROL names its vehicle: no broadcast
        return
    if system in (0, system_id) and component in (0, 1):
        handler(vehicle, peer, message)

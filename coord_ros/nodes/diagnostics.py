"""``diagnostic_msgs`` helpers: one status per follower / per monitor."""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from coord_ros.nodes.conversions import ns_to_stamp

LEVELS = {
    'optimal': DiagnosticStatus.OK,
    'relaxed': DiagnosticStatus.WARN,
    'no command': DiagnosticStatus.WARN,
    'degraded': DiagnosticStatus.ERROR,
    'failed': DiagnosticStatus.ERROR,
    'leader stale': DiagnosticStatus.STALE,
    'partner stale': DiagnosticStatus.STALE,
    'waiting': DiagnosticStatus.STALE,
    'inactive': DiagnosticStatus.STALE,
}


def status_array(stamp_ns, name, hardware_id, level, message, values):
    """A ``DiagnosticArray`` with one status; ``values`` is a dict of key -> printable."""
    array = DiagnosticArray()
    array.header.stamp = ns_to_stamp(stamp_ns)
    status = DiagnosticStatus(level=level, name=name, message=message,
                              hardware_id=hardware_id)
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    array.status = [status]
    return array

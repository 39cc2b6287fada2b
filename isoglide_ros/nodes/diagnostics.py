"""The /diagnostics status every node of the package publishes about once a period."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def publish_status(node, publisher, name, level, message, values):
    """Publish one diagnostic_msgs/DiagnosticStatus on `publisher` (a DiagnosticArray
    publisher of /diagnostics): `name` (e.g. 'isoglide_ros: dynamics_node'), the node's full
    name as hardware_id, `values` a {key: value} dict (values turned to str)."""
    status = DiagnosticStatus(level=level, name=name, message=message,
                              hardware_id=node.get_fully_qualified_name(),
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    publisher.publish(array)

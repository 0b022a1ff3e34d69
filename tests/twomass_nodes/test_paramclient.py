"""A value typed on the command line (``twomass param set``), read as the parameter's type."""

from __future__ import annotations

import pytest

from twomass_common.errors import ConfigError
from twomass_nodes.paramclient import parse_value


@pytest.mark.parametrize(("text", "like", "expected"), [
    ("30", 1.0, 30.0),          # an integer typed for a float parameter stays a float
    ("0.02", 1.0, 0.02),
    ("kalman", "none", "kalman"),
    ("true", "none", "true"),   # a string parameter takes the text as typed
    ("true", False, True),
    ("[1, 2]", [0], [1, 2]),
    ("{unbalanced", "x", "{unbalanced"),  # no YAML at all: the text itself
])
def test_values_take_the_type_of_the_parameter(text: str, like: object,
                                               expected: object) -> None:
    assert parse_value(text, like) == expected


def test_an_alias_bomb_is_refused_in_one_line() -> None:
    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True))
    with pytest.raises(ConfigError) as exc:
        parse_value(bomb, "x")
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 300


def test_an_integer_of_a_thousand_digits_is_refused() -> None:
    with pytest.raises(ConfigError):
        parse_value("9" * 1000, 1)


def test_a_start_asked_again_is_set_once_answered_and_a_refusal_names_why(
        ros_domain: int) -> None:
    """``set_again`` over DDS, between two participants: the value set, or the reason."""
    import threading

    import rclpy
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from twomass_nodes.paramclient import set_again

    made = []
    for name in ("asker", "server"):
        ctx = Context()
        rclpy.init(args=[], context=ctx, domain_id=ros_domain)
        made.append((ctx, rclpy.create_node(f"paramclient_{name}", context=ctx),
                     SingleThreadedExecutor(context=ctx)))
    (_, asker, ex), (_, server, server_ex) = made
    server.declare_parameter("running", False)
    server.declare_parameter("mode", "lockstep")
    server.add_on_set_parameters_callback(lambda ps: SetParametersResult(
        successful=all(p.name != "mode" for p in ps), reason="mode is fixed at launch"))
    server_ex.add_node(server)
    ex.add_node(asker)
    spinner = threading.Thread(target=server_ex.spin, daemon=True)
    spinner.start()
    try:
        set_again(asker, ex, "/paramclient_server", Parameter("running", value=True), 20.0)
        assert server.get_parameter("running").value is True
        with pytest.raises(ConfigError, match="refused mode = realtime: mode is fixed"):
            set_again(asker, ex, "/paramclient_server",
                      Parameter("mode", value="realtime"), 20.0)
        assert server.get_parameter("mode").value == "lockstep"
    finally:
        for ctx, node, executor in made:
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            rclpy.shutdown(context=ctx)
        spinner.join(timeout=5.0)

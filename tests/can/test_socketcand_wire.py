"""The socketcand text protocol: our lines parse with python-can's own parser; input is split safely."""

import can
from can.interfaces.socketcand.socketcand import convert_ascii_message_to_can_message, convert_can_message_to_ascii_message

from rig.can import socketcand as wire


def test_frame_lines_parse_with_python_cans_parser():
    msgs = [can.Message(arbitration_id=0x201, data=bytes([0x1A, 0x22, 0x03, 0x44]), is_extended_id=False),
            can.Message(arbitration_id=0x1ABCDEF0, data=b"", is_extended_id=True),
            can.Message(arbitration_id=0x080, data=bytes(range(8)), is_extended_id=False)]
    text = wire.frame_lines(msgs, 23.424242).decode()
    assert text.startswith("< frame 201 23.424242 1A220344 >")
    parsed = [convert_ascii_message_to_can_message(part + ">") for part in text.split(">")[:-1]]
    for got, sent in zip(parsed, msgs):
        assert got.arbitration_id == sent.arbitration_id and got.is_extended_id == sent.is_extended_id
        assert bytes(got.data) == bytes(sent.data) and got.timestamp == 23.424242
    single = wire.frame_line(0x7FF, b"\x00\xff", 1.5).decode()
    assert convert_ascii_message_to_can_message(single).data == bytearray(b"\x00\xff")


def test_parse_send_reads_what_python_can_writes():
    for msg in (can.Message(arbitration_id=0x110, data=[7], is_extended_id=False),
                can.Message(arbitration_id=0x100, data=[], is_extended_id=False),
                can.Message(arbitration_id=0x18FF0001, data=list(range(8)), is_extended_id=True)):
        token = convert_can_message_to_ascii_message(msg).encode()
        cmd = wire.parse_command(token)
        got = wire.parse_send(cmd.args)
        assert cmd.verb == "send" and got.arbitration_id == msg.arbitration_id
        assert bytes(got.data) == bytes(msg.data) and got.is_extended_id == msg.is_extended_id


def test_parse_send_refuses_malformed_frames():
    for args in [(), ("100",), ("800", "1", "0"), ("1234", "1", "0"), ("100", "9") + ("0",) * 9,
                 ("100", "2", "1"), ("100", "1", "1", "2"), ("100", "1", "zz"), ("100", "1", "123"),
                 ("100", "10", "0"), ("20000000", "0")]:
        assert wire.parse_send(args) is None, args
    assert wire.parse_command(b"< \xff\xfe >") is None
    assert wire.parse_command(b"<  >") is None


def test_token_buffer_splits_caps_and_counts():
    buf = wire.TokenBuffer(max_bytes=64)
    assert buf.feed(b"< open isu0 >< raw") == [b"< open isu0 >"]
    assert buf.feed(b"mode >\n< echo >") == [b"< rawmode >", b"< echo >"]
    assert buf.dropped == 0
    assert buf.feed(b"junk< echo >") == [b"< echo >"] and buf.dropped == 1
    assert buf.feed(b"< sen< send 100 0 >") == [b"< send 100 0 >"] and buf.dropped == 2
    assert buf.feed(b"<" + b"x" * 100) == [] and buf.dropped == 3  # an open '<' longer than the cap is dropped
    assert buf.feed(b"x >< echo >") == [b"< echo >"] and buf.dropped == 4  # the rest of it is junk
    assert buf.feed(b"< " + b"a" * 70 + b" >") == [] and buf.dropped == 5


def test_error_lines_cannot_close_early():
    assert wire.error("bad > thing") == b"< error bad ) thing >"

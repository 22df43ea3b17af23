"""The socketcand text protocol: our lines parse with python-can's own parser; input is split safely."""

import can
from hypothesis import given, settings
from hypothesis import strategies as st
from can.interfaces.socketcand.socketcand import convert_ascii_message_to_can_message, convert_can_message_to_ascii_message

from isu_bench.rig.can import socketcand as wire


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


# --- properties: whatever a client sends ----------------------------------------------------------
VALID = st.one_of(
    st.builds(lambda i, d: wire_send(i, d), st.integers(0, 0x7FF), st.binary(max_size=8)),
    st.just(b"< echo >"), st.just(b"< open isu0 >"), st.just(b"< rawmode >"))


def wire_send(ident: int, data: bytes) -> bytes:
    msg = can.Message(arbitration_id=ident, data=data, is_extended_id=False)
    return convert_can_message_to_ascii_message(msg).encode()


JUNK = st.one_of(st.binary(max_size=300),  # and junk that looks like the protocol: open elements, stray brackets
                 st.lists(st.sampled_from([b"<", b">", b" ", b"x" * 50, b"x" * 260, b"send", b"< send 1", b"\xff", b"\n"]),
                          max_size=12).map(b"".join))


@settings(max_examples=400, deadline=None)
@given(parts=st.lists(st.tuples(JUNK, VALID), max_size=12), tail=JUNK,
       cuts=st.lists(st.integers(0, 5000), max_size=20))
def test_junk_around_elements_never_raises_and_never_costs_an_element(parts, tail, cuts):
    """Arbitrary bytes between well-formed elements, the stream cut anywhere: every element comes out, in order."""
    stream = b"".join(junk + token for junk, token in parts) + tail
    buf = wire.TokenBuffer(max_bytes=256)
    tokens, last = [], 0
    for cut in sorted({c % (len(stream) + 1) for c in cuts}) + [len(stream)]:
        tokens += buf.feed(stream[last:cut])
        last = cut
    for token in tokens:  # every output is one element, never longer than the cap
        assert token[:1] == b"<" and token[-1:] == b">" and b"<" not in token[1:] and len(token) <= 256
        command = wire.parse_command(token)  # and the parsers never raise
        if command is not None and command.verb == "send":
            frame = wire.parse_send(command.args)
            assert frame is None or (len(frame.data) <= 8 and frame.arbitration_id <= 0x1FFFFFFF)
    wanted = iter(tokens)
    assert all(any(t == token for t in wanted) for _, token in parts)  # a subsequence: none lost


def test_an_over_long_open_element_does_not_swallow_the_next_one_cut_in_two():
    buf = wire.TokenBuffer(max_bytes=64)
    assert buf.feed(b"<" + b"x" * 100 + b"< se") == [] and buf.dropped == 1
    assert buf.feed(b"nd 100 0 >") == [b"< send 100 0 >"]

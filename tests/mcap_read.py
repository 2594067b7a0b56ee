"""Reading maglevd logs back in tests with the real mcap reader and protobuf decoder."""
import json

from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory


def read_log(path, topic):
    """All decoded messages of a topic in log-time order (CRCs validated)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        if topic == "/maglev/event":
            return [json.loads(m.data) for _, _, m in reader.iter_messages(topics=[topic])]
        return [d for _, _, _, d in reader.iter_decoded_messages(topics=[topic])]


def longest_stall(path):
    """(seconds, at t) of the longest interval between two consecutive logged samples:
    the longest the loop was held up (an injected card_hang, or the host)."""
    t = [m.t for m in read_log(path, "/maglev/sample")]
    gaps = [b - a for a, b in zip(t, t[1:])]
    k = max(range(len(gaps)), key=gaps.__getitem__)
    return gaps[k], t[k]


def summary(path):
    with open(path, "rb") as f:
        return make_reader(f, validate_crcs=True).get_summary()


def raw_payloads(path, topic):
    with open(path, "rb") as f:
        return [m.data for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def stream_messages(path, topic):
    """(messages, error) from a streaming read that stops at the first damaged record."""
    channels, out, error = {}, [], None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and channels.get(record.channel_id) == topic:
                    out.append(record)
        except Exception as e:       # the truncated tail
            error = e
    return out, error

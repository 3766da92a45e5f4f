"""The Python side of the DDS interop tests: a CycloneDDS participant kept on one interface, a
line of JSON on stdout per event (what the Rust side waits for, see peer.rs), and a clean exit on
SIGTERM. Robot-independent: a peer script imports this and declares its own types."""

import json
import os
import signal
import sys
import time

INTERFACE = os.environ.get("OBQAC_DDS_INTERFACE", "lo")

# Before cyclonedds creates a domain: keep every DDS packet on the interface under test.
os.environ["CYCLONEDDS_URI"] = (
    "<CycloneDDS><Domain><General><Interfaces>"
    f'<NetworkInterface name="{INTERFACE}"/>'
    "</Interfaces></General>"
    # Without multicast (Linux's lo has none by default) discovery is unicast: a well-known port
    # per participant index, and the local ports of the first indices as peers.
    "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>"
    '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
    "</Domain></CycloneDDS>"
)

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.core import Qos, Policy  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.util import duration  # noqa: E402
from cyclonedds.internal import InvalidSample  # noqa: E402

_stop = False


def _on_term(*_):
    global _stop
    _stop = True


signal.signal(signal.SIGTERM, _on_term)
signal.signal(signal.SIGINT, _on_term)


def stopping():
    """True once SIGTERM or SIGINT arrived."""
    return _stop


def emit(event, **fields):
    """One event, one JSON line on stdout."""
    fields["event"] = event
    fields["t"] = time.monotonic()
    sys.stdout.write(json.dumps(fields) + "\n")
    sys.stdout.flush()


def participant(domain_id):
    return DomainParticipant(int(domain_id))


# Cyclone's defaults, as Unitree's SDK gets them (it passes no QoS): spelled out so the tests do
# not depend on a binding's defaults.
WRITER_QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
                 Policy.History.KeepLast(1))
READER_QOS = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(16))


def writer(dp, name, cls):
    return DataWriter(dp, Topic(dp, name, cls), qos=WRITER_QOS)


def reader(dp, name, cls):
    return DataReader(dp, Topic(dp, name, cls), qos=READER_QOS)


def take(rd, n=64):
    """The valid samples waiting (a writer that goes away leaves an invalid one behind)."""
    return [s for s in rd.take(N=n) if not isinstance(s, InvalidSample)]


def matched(entity):
    """How many peers an endpoint is matched with."""
    try:
        return len(entity.get_matched_subscriptions())
    except AttributeError:
        return len(entity.get_matched_publications())


def main(body):
    """Runs `body()`; an exception becomes an `error` event and exit status 1."""
    try:
        body()
    except Exception as e:  # noqa: BLE001 - reported to the Rust side, which fails the test
        emit("error", message=f"{type(e).__name__}: {e}")
        sys.exit(1)
    emit("stopped")

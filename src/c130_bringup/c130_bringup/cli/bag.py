"""``ros2 bag info`` (no ROS needed: it reads ``metadata.yaml``, or the rosbag2 metadata
record of a ``.mcap`` file) and ``ros2 bag play`` (``replay``, imported only then).

The info text is rosbag2's: the same fields, widths, units and time formats, from the
same metadata, so a bag's summary reads as on any ROS 2 machine.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import yaml

from c130_bringup.cli import Verb

METADATA_FILE = "metadata.yaml"
#: rosbag2 aligns every value after its longest label, "Topic information: ".
INDENT = 19
_UNITS = ("B", "KiB", "MiB", "GiB", "TiB")


def existing_path(value: str) -> str:
    """argparse's check of a bag path, with rosbag2's words."""
    if not os.path.exists(value):
        raise argparse.ArgumentTypeError(f"Bag path '{value}' does not exist!")
    return value


def format_size(size: int) -> str:
    """1.5 KiB, as rosbag2 rounds it (whole bytes below 1 KiB, one decimal above)."""
    value, unit = float(size), 0
    while value >= 1024 and unit < len(_UNITS) - 1:
        value /= 1024
        unit += 1
    return f"{value:.{0 if unit == 0 else 1}f} {_UNITS[unit]}"


def format_seconds(ns: int) -> str:
    """'12.000000500', nanoseconds as seconds with nine decimals."""
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def format_time(ns: int) -> str:
    """'Jan  1 1970 00:00:12.000000500 (12.000000500)', in local time as rosbag2 prints."""
    local = time.localtime(ns // 1_000_000_000)
    return (f"{time.strftime('%b %e %Y %H:%M:%S', local)}.{ns % 1_000_000_000:09d} "
            f"({format_seconds(ns)})")


def is_service_event_topic(name: str, type_name: str) -> bool:
    """rosbag2 records a service's events on ``<service>/_service_event``; info lists
    those apart."""
    return ("/srv/" in type_name and type_name.endswith("_Event")
            and name.endswith("/_service_event"))


def _aligned(lines: list[str]) -> str:
    if not lines:
        return "\n"
    return "".join((" " * INDENT if i else "") + line + "\n" for i, line in enumerate(lines))


def format_bag_info(info: dict, bag_size: int) -> str:
    """rosbag2's ``ros2 bag info`` text for a bag's ``rosbag2_bagfile_information`` and
    its size in bytes (what ``print`` shows, a blank line first)."""
    start = int(info["starting_time"]["nanoseconds_since_epoch"])
    duration = int(info["duration"]["nanoseconds"])
    entries = info.get("topics_with_message_count") or []
    topics = [e for e in entries if not is_service_event_topic(
        e["topic_metadata"]["name"], e["topic_metadata"]["type"])]
    services = [e for e in entries if e not in topics]
    topic_lines = [f"Topic: {e['topic_metadata']['name']} | Type: {e['topic_metadata']['type']}"
                   f" | Count: {e['message_count']} | Serialization Format: "
                   f"{e['topic_metadata']['serialization_format']}" for e in topics]
    service_lines = [
        f"Service: {e['topic_metadata']['name'][:-len('/_service_event')]} | Type: "
        f"{e['topic_metadata']['type'][:-len('_Event')]} | Event Count: {e['message_count']} | "
        f"Serialization Format: {e['topic_metadata']['serialization_format']}" for e in services]
    messages = int(info["message_count"]) - sum(int(e["message_count"]) for e in services)
    return ("\n"
            f"Files:             {_aligned(list(info.get('relative_file_paths') or []))}"
            f"Bag size:          {format_size(bag_size)}\n"
            f"Storage id:        {info['storage_identifier']}\n"
            f"ROS Distro:        {info.get('ros_distro') or 'unknown'}\n"
            f"Duration:          {format_seconds(duration)}s\n"
            f"Start:             {format_time(start)}\n"
            f"End:               {format_time(start + duration)}\n"
            f"Messages:          {messages}\n"
            f"Topic information: {_aligned(topic_lines)}"
            f"Service:           {len(services)}\n"
            "Service information: "
            + ("".join((" " * (INDENT + 2) if i else "") + line + "\n"
                       for i, line in enumerate(service_lines)) if service_lines else ""))


def read_bag_info(path) -> tuple[dict, int]:
    """(rosbag2_bagfile_information, size in bytes) of a bag directory (its
    ``metadata.yaml``; the size is that of the files in it, as rosbag2 counts) or of one
    ``.mcap`` file (the rosbag2 metadata record a finished file holds). RuntimeError with
    rosbag2's words when there is none."""
    path = Path(path)
    if path.is_dir():
        metadata = path / METADATA_FILE
        if not metadata.is_file():
            raise RuntimeError(f"Could not find metadata in bag directory {path}")
        try:
            info = yaml.safe_load(metadata.read_text())["rosbag2_bagfile_information"]
        except (yaml.YAMLError, TypeError, KeyError) as err:
            raise RuntimeError(f"Exception on parsing info file: {err}") from None
        size = sum(entry.stat().st_size for entry in path.iterdir() if entry.is_file())
        return info, size
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as stream:
            for record in make_reader(stream).iter_metadata():
                if record.name == "rosbag2":
                    return (yaml.safe_load(record.metadata["serialized_metadata"]),
                            path.stat().st_size)
    except (McapError, OSError, ValueError, EOFError):
        pass
    raise RuntimeError(f"No plugin detected that could open file {path} (our bags: a "
                       f"finished .mcap, or a directory with {METADATA_FILE})")


def add_info_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag_path", type=existing_path, help="Bag to open")
    parser.add_argument("-s", "--storage", default="", choices=["", "mcap"],
                        help="Storage implementation of bag (this project writes mcap)")
    parser.add_argument("-t", "--topic-name", action="store_true",
                        help="Only display topic names.")


def info(args):
    metadata, size = read_bag_info(args.bag_path)
    if args.topic_name:
        for entry in metadata.get("topics_with_message_count") or []:
            topic = entry["topic_metadata"]
            if not is_service_event_topic(topic["name"], topic["type"]):
                print(topic["name"])
    else:
        print(format_bag_info(metadata, size))


def add_play_arguments(parser: argparse.ArgumentParser) -> None:
    from c130_bringup.cli import replay

    replay.add_arguments(parser)


def play(args):
    from c130_bringup.cli import replay

    return replay.play(args)


#: What the project has where ros2bag has a verb that we do not.
INSTEAD = {
    "record": "this project's recorder records the contract's topics into a rosbag2 bag: "
              "ros2 run c130_bringup recorder --ros-args -p bag:=DIR (docs/campaigns.md, "
              "'The recorder and replay'); bringup and campaign start it themselves",
}

VERBS = {
    "info": Verb("Print information about a bag to the screen", add_info_arguments, info),
    "play": Verb("Play back ROS data from a bag (as `ros2 run c130_bringup replay`)",
                 add_play_arguments, play),
}

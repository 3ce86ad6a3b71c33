"""Command-line values: the MAVLink 2 signing key."""

import argparse
import hashlib

import pytest

from fc.process.inputs import signing_key


def test_a_passphrase_is_hashed_as_mavproxy_hashes_it():
    assert signing_key("correct horse") == hashlib.sha256(b"correct horse").digest()


def test_64_hex_digits_are_the_key_itself():
    key = bytes(range(32))
    assert signing_key(key.hex()) == key and signing_key(key.hex().upper()) == key


def test_at_file_reads_the_first_line(tmp_path):
    f = tmp_path / "key"
    f.write_text("correct horse\nignored\n")
    assert signing_key(f"@{f}") == signing_key("correct horse")


@pytest.mark.parametrize(("text", "expected"), [("", "empty"), ("@/no/such/key", "cannot read a signing key")])
def test_bad_keys_are_clear_errors(text, expected):
    with pytest.raises(argparse.ArgumentTypeError, match=expected):
        signing_key(text)

"""Domain ids claimed by one process are not handed to another until released."""

import subprocess
import sys

from ac_common.domains import DOMAINS, claim_domains, release

HOLDER = '''
import sys
from ac_common.domains import claim_domains
print(*claim_domains(3), flush=True)
sys.stdin.read()
'''


def only(domains):
    """`avoid` that leaves exactly these domains to choose from."""
    return set(DOMAINS) - set(domains)


def test_another_process_never_gets_a_claimed_domain():
    holder = subprocess.Popen(
        [sys.executable, '-c', HOLDER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        theirs = set(map(int, holder.stdout.readline().split()))
        assert len(theirs) == 3
        mine = claim_domains(20)
        assert len(set(mine)) == 20 and not theirs & set(mine)
        release(mine)
    finally:
        holder.stdin.close()
        holder.wait(timeout=10)
    # Their locks went with their process.
    again = claim_domains(3, avoid=only(theirs))
    assert set(again) == theirs
    release(again)


def test_avoid_and_release():
    first = claim_domains(2, avoid={1, 2, 3})
    assert not {1, 2, 3} & set(first)
    release(first)
    assert set(claim_domains(2, avoid=only(first))) == set(first)
    release(first)

"""The first outputs of stack-prng's LCG for seed 12345, in Python's own integer arithmetic
(the reference of prng/src/lib.rs's test): python3 tools/reference/prng.py"""

A, C, M = 6364136223846793005, 1442695040888963407, 2**64

s = 12345
for _ in range(3):
    s = (s * A + C) % M
    print(s, (s >> 11) / 2**53)

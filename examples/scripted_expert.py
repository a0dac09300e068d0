"""A scripted expert: teaches a session on a prefpolicy server by ranking each query's
treatments with a simple rule, through ``prefpolicy.client``, until the session's planned
answers are given (or, with ppl-ei, the server says the expert can stop).

    python examples/scripted_expert.py --url http://127.0.0.1:8000 --token TOKEN
    python examples/scripted_expert.py --url … --token … --mode ranking --rule survival

Rules: ``score`` ranks by the treatment's score, max over months of max(tumor, toxicity),
lower first (the oracle's rule); ``survival`` by the survival probability at the end of
the horizon, higher first, two treatments within ``--tie`` of each other tied.
``prefpolicy users add NAME`` prints a token.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from prefpolicy.client import Client, PrefpolicyError
from prefpolicy.client.responses import ShownPolicyOut


def by_score(policies: Sequence[ShownPolicyOut], tie: float) -> list[list[int]]:
    """Lower score first; scores within ``tie`` of the level's first are tied."""
    return _levels(sorted(policies, key=lambda p: p.outcome.score),
                   lambda p: p.outcome.score, tie)


def by_survival(policies: Sequence[ShownPolicyOut], tie: float) -> list[list[int]]:
    """Higher survival at the horizon's end first; within ``tie`` of each other tied."""
    return _levels(sorted(policies, key=lambda p: -p.outcome.survival_end),
                   lambda p: p.outcome.survival_end, tie)


def _levels(ordered: list[ShownPolicyOut], value, tie: float) -> list[list[int]]:
    levels: list[list[int]] = []
    first = None
    for policy in ordered:
        if first is not None and abs(value(policy) - first) <= tie:
            levels[-1].append(policy.id)
        else:
            levels.append([policy.id])
            first = value(policy)
    return levels


RULES = {"score": by_score, "survival": by_survival}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--url", required=True, help="the server, as http://host:port")
    parser.add_argument("--token", required=True, help="an API token")
    parser.add_argument("--mode", choices=("pair", "ranking"), default="pair",
                        help="pair: two treatments a query; ranking: --size of them")
    parser.add_argument("--size", type=int, default=4,
                        help="ranking mode: treatments a query shows, 2 to 20 (default 4)")
    parser.add_argument("--method", default="ppl-ei",
                        choices=("ppl-ei", "ppl", "ppl-parametric", "es"))
    parser.add_argument("--answers", type=int, default=30,
                        help="planned answers: the session is done after them, 1 to 1000")
    parser.add_argument("--rule", choices=sorted(RULES), default="score")
    parser.add_argument("--tie", type=float, default=0.0,
                        help="values within this of each other are tied, >= 0 (default 0)")
    parser.add_argument("--seed", type=int, default=None, help="the learner's seed")
    parser.add_argument("--settings", type=json.loads, default={},
                        help='advanced learner settings as JSON, e.g. \'{"rounds": 3}\'')
    parser.add_argument("--keep", action="store_true", help="keep the session (default: "
                                                            "delete it at the end)")
    args = parser.parse_args(argv)
    if args.tie < 0:
        parser.error("--tie must be >= 0")
    rank = RULES[args.rule]
    fields = {"method": args.method, "query_mode": args.mode, "planned_answers": args.answers,
              "settings": args.settings, "seed": args.seed}
    if args.mode == "ranking":
        fields["ranking_size"] = args.size
    try:
        with Client(args.url, args.token) as pp:
            s = pp.sessions.create(name=f"scripted expert ({args.rule})", **fields)
            print(f"session {s.id}: {args.method}, {args.mode} mode, {args.answers} answers")
            while not (q := s.ask()).done and not q.can_stop:
                ranking = rank(q.policies, args.tie)
                s.tell(q, ranking)
                print(f"query {q.id}: {ranking}")
            best = s.best()
            why = "the server says it can stop" if q.can_stop else "planned answers given"
            print(f"done after {q.n_answers} answers ({why}); recommended policy {best.id}: "
                  f"{best.outcome.summary}")
            if not args.keep:
                s.delete()
    except PrefpolicyError as error:
        print(f"refused: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

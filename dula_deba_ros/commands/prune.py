"""``prune``: remove the hidden units of a DULA/DEBA checkpoint that no input activates.

The units whose ReLU is 0 for every row of a sample of the whole input domain (uniform in the
ranges of motion, the label-balanced distribution and the input box, each with random task
parameters; ``surrogates/prune.py``) are removed; the same function, fewer multiplications.
The pruned model is scored again on the held-out test sets, and both models' agreement is
printed as JSON.
"""
import argparse
import json
import pathlib


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``prune`` options to ``parser``."""
    parser.add_argument('checkpoint', type=pathlib.Path, help='a DULA or DEBA checkpoint')
    parser.add_argument('--out', type=pathlib.Path,
                        help='where the pruned checkpoint goes (default: over CHECKPOINT)')
    parser.add_argument('--samples', type=int, default=400_000,
                        help='rows of each of the three domain samples')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--test-size', type=int, default=200_000,
                        help='postures in each held-out test set')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba prune``; return the exit status."""
    import numpy as np

    from dula_deba_ros.surrogates.checkpoint import load_checkpoint, save_checkpoint
    from dula_deba_ros.surrogates.evaluation import make_test_sets, score_test_sets
    from dula_deba_ros.surrogates.prune import domain_inputs, prune_dead_units

    model, thresholds, payload = load_checkpoint(args.checkpoint)
    kind = model.config.kind
    inputs = domain_inputs(kind, np.random.default_rng([args.seed, 9]), args.samples,
                           thresholds)
    pruned, removed = prune_dead_units(model, inputs)
    sets = make_test_sets(kind, args.test_size, args.seed + 1000, thresholds)
    before = score_test_sets(model, kind, thresholds=thresholds, sets=sets)
    after = score_test_sets(pruned, kind, thresholds=thresholds, sets=sets)
    metrics = dict(payload['metrics'], test=after, pruned={
        'hidden_before': list(model.config.hidden), 'removed': removed,
        'domain_rows': len(inputs)})
    save_checkpoint(args.out or args.checkpoint, pruned, thresholds, metrics=metrics,
                    training=payload['training'])
    print(json.dumps({
        'out': str(args.out or args.checkpoint), 'hidden_before': list(model.config.hidden),
        'hidden_after': list(pruned.config.hidden), 'removed': removed,
        'accuracy_before': {name: m['accuracy'] for name, m in before.items()},
        'accuracy_after': {name: m['accuracy'] for name, m in after.items()}}))
    return 0

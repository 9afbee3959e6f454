"""What Drake's evaluator walks in symbolic expressions, for the
benchmark scripts (pydrake only: a baseline checkout's run imports it
too)."""

from pydrake.symbolic import ExpressionKind


def walked(trees):
    """[nodes, variable reads, std::pow calls] of evaluating the
    expressions ``trees`` once, as Drake's Expression::Evaluate walks them:
    no subtree is shared; a sum c0 + sum c_i t_i evaluates each t_i and
    multiplies it by c_i (Unapply's products c_i t_i are no nodes); a
    product raises each factor to its exponent with std::pow, as does a
    pow; each variable is one look-up in the Environment."""
    count = [0, 0, 0]

    def walk(e):
        count[0] += 1
        if isinstance(e, float) or e.get_kind() == ExpressionKind.Constant:
            return
        if e.get_kind() == ExpressionKind.Var:
            count[1] += 1
            return
        args = e.Unapply()[1]
        if e.get_kind() == ExpressionKind.Add:
            for term in args[1:]:
                factors = term.Unapply()[1][1:] if (
                    term.get_kind() == ExpressionKind.Mul) else [term]
                if len(factors) == 1:
                    walk(factors[0])
                else:
                    count[0] += 1
                    for f in factors:
                        factor(f)
        elif e.get_kind() == ExpressionKind.Mul:
            for f in args[1:]:
                factor(f)
        else:
            count[2] += e.get_kind() == ExpressionKind.Pow
            for a in args:
                walk(a)

    def factor(f):  # base^exponent: one std::pow
        count[2] += 1
        if not isinstance(f, float) and f.get_kind() == ExpressionKind.Pow:
            count[0] += 1
            walk(f.Unapply()[1][0])
        else:
            walk(f)

    for t in trees:
        walk(t)
    return count

"""The glossary: one definition for every symbol the pages and the lessons print, and the reader that finds
symbols in a text (plain, Markdown with $…$ math, or LaTeX) so that a page can show the definitions of what
it prints as help text and a test can fail on a symbol that has none.

A symbol, to the reader, is a Greek letter or ∇, a letter with a subscript or superscript (T_max, J_t, l^j,
Pᵗ), a letter starred (J*), a single letter standing alone (N, d, S), or a norm's subscript (‖·‖_TV).
Index subscripts and superscripts (θ_t, δ_i, η_{t+1}, l_t^j) are read as their symbol (θ, δ, η, l).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache


@dataclass(frozen=True)
class Term:
    """One symbol: as the pages print it, what it means, and its other spellings."""

    symbol: str
    meaning: str
    forms: tuple[str, ...] = ()
    """Other spellings the reader finds for the same symbol (LaTeX is read as Unicode: \\tau_{mix} is τ_mix)."""


TERMS: tuple[Term, ...] = (
    # -- policies and their chains ------------------------------------------------------------------------------
    Term("π", "the policy: π_θ(a|s) is the probability of action a in state s (softmax of θ).", ("π_θ",)),
    Term("π_β", "the sharpened policy softmax(β · 1[the move along a shortest path to the goal])."),
    Term(
        "θ",
        "the actor's parameters: one logit per state and action (θ* an optimal one; Δθ one iteration's change).",
        ("θ*", "Δθ"),
    ),
    Term(
        "d",
        "the stationary distribution: the long-run fraction of time the policy's chain spends in each state.",
        ("d_θ", "d_π"),
    ),
    Term("‖·‖_d", "a norm weighted by d: states the policy visits often count more.", ("_d",)),
    Term(
        "τ_mix",
        "the mixing time: the fewest steps t with max_s ‖Pᵗ(s,·) − d‖_TV ≤ 1/4 (ε = 1/4), for the policy in use.",
        ("τ^θ_mix", "τ^θ_t_mix", "τ_mix^θ", "τ_mix^θ_t", "τ"),
    ),
    Term("ε", "a tolerance: ε = 1/4 in the definition of τ_mix; in Table 1, the accuracy E‖∇J‖² ≤ ε."),
    Term("max_s", "the largest over start states s (the worst start).", ("sup_s",)),
    Term("max_t", "the largest over iterations t.", ("min_t",)),
    Term(
        "β",
        "the sharpness of π_β (0: uniform, large: nearly deterministic); in Algorithm 1, β_t is the critic's step size.",
    ),
    Term(
        "ζ",
        "ζ, ρ: constants of a fast-mixing assumption, distance ≤ ζρᵗ for every policy (not needed by MAC).",
        ("ρ", "ζρᵗ"),
    ),
    # -- what is learned and what is true ------------------------------------------------------------------------
    Term("J", "the average reward of a policy: the long-run reward per step, J(θ) = d_θ · r_θ (exact on every chart)."),
    Term("J*", "the optimal average reward: the best J any policy reaches on this grid."),
    Term(
        "V",
        "the differential value V(s): how much more reward starting at s collects than the average; V_θ is the "
        "policy's true one, V_ω(s) = φ(s)ᵀω the critic's.",
        ("V_ω", "V_θ"),
    ),
    Term("Q", "the differential action value Q(s, a)."),
    Term(
        "∇J",
        "the policy gradient ∂J/∂θ: where θ should move to raise J; its norm falls to 0 at a stationary point.",
        ("∇", "∇_θ", "∇log", "∇_θlog"),
    ),
    Term("η", "the average-reward tracker: the learner's running estimate of J."),
    Term("ω", "the critic's weights: V_ω(s) = φ(s)ᵀω."),
    Term(
        "φ",
        "the critic's features of a state, φ(s) (one-hot for 'tabular'); Φ stacks them, one row per state.",
        ("Φ", "Φω", "ϕ"),
    ),
    Term("δ", "the TD error of a sample: δ_i = r_i − η + φ(s_{i+1})ᵀω − φ(s_i)ᵀω.", ("δφ", "δ^π_θ", "δ^π")),
    Term("f", "the per-sample term of the reward tracker, f_i = r_i − η (η follows its estimate)."),
    Term("g", "the per-sample term of the critic, g_i = δ_i φ(s_i) (ω follows its estimate)."),
    Term("ĝ", "one estimate of the policy gradient ∇J (E ĝ its mean over many estimates)."),
    Term("h", "the per-sample term of the actor, h_i = δ_i ∇log π_θ(a_i|s_i) (θ follows its estimate)."),
    Term("α", "α_t: the actor's step size."),
    Term("γ", "γ_t: the reward tracker's step size."),
    Term("ν", "ν, σ: the exponents of the 'theory' step-size schedule (β_t, γ_t ∝ (1+t)^−ν, α_t ∝ (1+t)^−σ).", ("σ",)),
    Term("R_ω", "the critic's radius: ω is projected back into ‖ω‖ ≤ R_ω."),
    Term("Π", "Π_Ω: the projection onto the ball ‖ω‖ ≤ R_ω.", ("Π_Ω", "Ω", "Π_ωR_ω")),
    # -- rollouts and the MLMC estimator -----------------------------------------------------------------------
    Term("N", "a rollout length in samples: vanilla AC's fixed N, MAC's N_t = 2^j_t."),
    Term("T_max", "MAC's longest rollout: a level j with 2^j > T_max drops its correction."),
    Term("j", "the MLMC level, drawn with P(j) = 2^−j; a rollout of level j has 2^j samples.", ("j_t", "j_max")),
    Term("J_t", "the paper's name for the level j of iteration t (here J is the average reward)."),
    Term(
        "l",
        "l^j: the mean of the first 2^j per-sample terms (l stands for f, g or h); l^MLMC the MLMC estimate.",
        ("l^MLMC", "l^j", "l^0", "l^k"),
    ),
    Term("k", "in l^k: a level below the drawn one (l^k averages the first 2^k per-sample terms)."),
    Term("w", "w_i: the weight of the i-th sample in an estimate, l = Σ_i w_i l_i.", ("w_i", "w_1")),
    Term(
        "b_N",
        "the rollout bias of a fixed N: max_s ‖(1/N) Σ_{t<N} Pᵗ(s,·) − d‖_TV, how far an N-sample average is from the truth.",
    ),
    Term("Σ", "a sum (over the index written under it).", ("Σ_a", "Σ_i", "Σ_j", "Σ_s", "Σ_t", "Σ_k")),
    Term(
        "E", "an expectation (the mean over the randomness); E_t-1 given everything up to iteration t − 1.", ("E_t-1",)
    ),
    Term("O", "O(·), Õ(·): grows at most like (Õ ignores log factors).", ("Õ",)),
    Term("G_L", "a bound on the per-sample policy-gradient terms (Prop. 3.1)."),
    Term("E_app", "the approximation error of the critic's features (0 for tabular features).", ("ℰ_app",)),
    Term(
        "n",
        "a count: the seeds a mean is taken over (n − 1 degrees of freedom), or the estimates per point in the MLMC lab.",
    ),
    Term("m", "in 'm ± s': the mean over ten calibration seeds ± their standard deviation s."),
    # -- the grid world ---------------------------------------------------------------------------------------
    Term("S", "the start cell; the goal and the traps send the agent back to it."),
    Term("G", "a goal cell: the step that lands on it earns the goal reward and returns the agent to S."),
    Term("H", "a trap cell: the step that lands on it earns the trap reward and returns the agent to S."),
    Term(
        "s", "a state (a free cell of the grid); s′ the next state; s¹ … sⁿ⁺¹ the states of one rollout.", ("s′", "s¹")
    ),
    Term("a", "an action: stay, up, down, left or right."),
    Term("r", "a reward; r_i the reward of the i-th sample of a rollout.", ("r_θ",)),
    Term(
        "t",
        "the iteration (in Pᵗ and a TV curve, the number of steps; a Student t interval: the t law of a mean over few seeds).",
    ),
    Term("i", "the index of a sample within one rollout."),
    Term("T", "the number of iterations a bound averages over (the convergence-rate theorem)."),
    Term("P", "a probability: P(s, a, s′) of moving to s′, or P(j) of drawing level j.", ("P_θ", "P_π", "p")),
    Term("Pᵗ", "Pᵗ(s,·): the law of the state t steps after starting at s, under the policy."),
    Term("μ", "μ₀: the law of the first state.", ("μ₀",)),
)
"""Every symbol, once. tests/test_notation.py reads every page and lesson and fails on a symbol missing here."""

PHRASES: tuple[Term, ...] = (
    Term(
        "TV",
        "total-variation distance between two laws: the largest difference in the probability they give any set of states.",
        ("_TV",),
    ),
    Term(
        "noise floor", "√(variance / n) of the mean of n estimates: a bias below it cannot be told from sampling noise."
    ),
    Term("J/J*", "the fraction of the optimum reached: 1 is optimal, 0 no reward."),
    Term(
        "95% band",
        "the mean over seeds ± the 95% Student-t interval (how far the mean of the seeds may be from the true mean).",
    ),
)
"""Words and abbreviations a page uses as notation, found in a text as words (`terms_in`): the symbol reader
cannot tell them from plain words."""

_BY_FORM = {form: term for term in (*TERMS, *PHRASES) for form in (term.symbol, *term.forms)}

GREEK = "α-ωΑ-Ωϕϵϑς"
_LATEX = {
    "alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "eta": "η", "theta": "θ", "omega": "ω", "tau": "τ",
    "pi": "π", "phi": "φ", "sigma": "σ", "nu": "ν", "epsilon": "ε", "varepsilon": "ε", "Pi": "Π", "Omega": "Ω",
    "nabla": "∇", "lambda": "λ", "mu": "μ", "rho": "ρ", "xi": "ξ", "zeta": "ζ", "sum": "Σ", "Sigma": "Σ",
    "Phi": "Φ", "mathcal{E}": "ℰ", "mathcal{O}": "O", "kappa": "κ", "iota": "ι", "chi": "χ", "psi": "ψ",
    "upsilon": "υ", "varphi": "φ", "vartheta": "ϑ", "varrho": "ρ", "varsigma": "ς", "omicron": "ο", "Gamma": "Γ",
    "Delta": "Δ", "Theta": "Θ", "Lambda": "Λ", "Xi": "Ξ", "Psi": "Ψ", "Upsilon": "Υ",
}  # fmt: skip
_WRAPPERS = r"\\(?:mathrm|mathcal|mathbb|mathbf|text|textstyle|boldsymbol|operatorname|tilde|hat|bar)\s*\{([^{}]*)\}"
_INDEX = r"(?:t|i|k|0|1|j|t\+1|t-1|i\+1|j-1|j_t|j_t-1|j_max|θ_t|θt|N)"
_STRIP = re.compile(rf"(?:_{_INDEX}|\^{_INDEX}|\^MLMC|\^2|²|₀|\^\(θ_t\))$")
_SUB = rf"[_^](?:\([^()\s]*\)|[A-Za-z0-9{GREEK}]+(?:[+\-]1(?![0-9]))?)"
LATIN = "A-Za-zÀ-ÖØ-öø-ɏ"  # with accented letters (ĝ), without × and ÷
_TOKEN = re.compile(rf"(?<![{LATIN}0-9{GREEK}_∇%'’])∇?[{LATIN}{GREEK}ℰ∇][{LATIN}0-9{GREEK}]*(?:{_SUB}|[ᵗ⁰¹²³₀′])*\*?")
_NOT_SYMBOLS = {"a", "A", "B", "C", "I", "A′", "B′"}  # English "a", "I"; setups A, B; the study's parts A-C, A′, B′
_ABBREVIATIONS = re.compile(
    r"\b(?:e\.g\.|i\.e\.|i\.i\.d\.|s\.e\.|vs\.)|(?<=Figure )(\d+)\([a-z]\)|(?<=/)s\b"
)  # /s: per second


def _from_latex(tex: str) -> str:
    s = tex
    for _ in range(3):
        s = re.sub(_WRAPPERS, r" \1 ", s)
    for name, char in sorted(_LATEX.items(), key=lambda kv: -len(kv[0])):
        s = re.sub(r"\\" + re.escape(name) + r"(?![A-Za-z])", char, s)
    s = re.sub(r"\\(max|min|sup|lim|log|exp)(?![A-Za-z])", r" \1 ", s)  # operators: read as words (T_{\max})
    s = re.sub(r"\\[A-Za-z]+|\\.", " ", s)  # \max, \le, \frac, \lfloor, \, ...: operators and spacing
    for _ in range(2):
        s = re.sub(r"([_^])\{\s*([^{}]*?)\s*\}", lambda m: m.group(1) + m.group(2).replace(" ", ""), s)
    return s.replace("{", " ").replace("}", " ")


def _plain(text: str) -> str:
    text = re.sub(r"`[^`]*`", " ", text)  # code: a file or a command, not notation
    text = re.sub(r"%\{[^}]*\}", " ", text)  # plotly's hover placeholders
    text = re.sub(r"</?[a-z]+[^<>]*>", " ", text)  # plotly's HTML tags (<b>, <br>)
    text = re.sub(r"\$([^$]*)\$", lambda m: " " + _from_latex(m.group(1)) + " ", text)
    text = text.replace("**", " ")
    text = re.sub(r"(?<![\w*])\*(?=\S)([^*\n]+?)(?<=\S)\*(?![\w*])", r" \1 ", text)  # *emphasis*, not J*
    return _ABBREVIATIONS.sub(" ", text)


def symbols_in(text: str, latex: bool = False) -> list[str]:
    """The symbols of `text` in order of first appearance, each once (`latex`: the whole text is LaTeX)."""
    body = _from_latex(text) if latex else _plain(text)
    out: list[str] = []
    for m in _TOKEN.finditer(body):
        token = m.group(0)
        if token.endswith("*") and len(token) > 2:
            token = token[:-1]
        if token in _NOT_SYMBOLS:
            continue
        head = re.split(r"[_^]", token)[0]
        if ("_" in token and len(head) > 3 and not re.search(f"[{GREEK}]", head)) or (
            len(token) > 1 and not re.search(rf"[{GREEK}∇ℰ_^*ᵗ⁰¹²³₀′]", token)
        ):
            continue  # a plain word or an identifier (an equation's label: eq. mlmc_2)
        if re.match(r"(?:max|min|sup|lim)_", token) and token not in _BY_FORM:
            token = token.split("_")[0] + "_" + token.split("_")[1][:1]
        if token not in out:
            out.append(token)
    for m in re.finditer(r"[‖)|]_([A-Za-z]+)", body):  # a norm's subscript: ‖·‖_TV
        if "_" + m.group(1) not in out:
            out.append("_" + m.group(1))
    return out


def term(token: str) -> Term | None:
    """The glossary's term for a symbol as `symbols_in` reads it (index subscripts dropped), or None."""
    seen = token
    while True:
        if seen in _BY_FORM:
            return _BY_FORM[seen]
        shorter = _STRIP.sub("", seen)
        if shorter == seen or not shorter:
            return None
        seen = shorter


def undefined(text: str, latex: bool = False) -> list[str]:
    """The symbols of `text` the glossary does not define."""
    return [s for s in symbols_in(text, latex) if term(s) is None]


def _says(text: str, phrase: str) -> bool:
    """Whether `text` uses `phrase` as a word (a lower-case phrase in any case: "Noise floor")."""
    flags = re.IGNORECASE if phrase.islower() else 0
    return re.search(rf"(?<!\w){re.escape(phrase)}(?!\w)", text, flags) is not None


def terms_in(*texts: str, latex: bool = False) -> list[Term]:
    """The glossary's terms for the symbols of `texts`, each once, in order."""
    out: list[Term] = []
    for text in texts:
        out += [p for p in PHRASES if _says(text, p.symbol) and p not in out]
        for s in symbols_in(text, latex):
            t = term(s)
            if t is not None and t not in out:
                out.append(t)
    return out


@lru_cache(maxsize=4096)
def help_for(*texts: str, latex: bool = False) -> str | None:
    """Help text defining the symbols of `texts` (one line each), or None when they print none. Cached: the
    live pages ask it for the same texts several times a second."""
    found = terms_in(*texts, latex=latex)
    if not found:
        return None
    return "  \n".join(f"**{t.symbol}**: {t.meaning}" for t in found)


def glossary_markdown() -> str:
    """Every term, one line each (the sidebar's Symbols box)."""
    return "  \n".join(f"**{t.symbol}**: {t.meaning}" for t in (*TERMS, *PHRASES))

"""Home: what MAC Lab is and where to start."""

import streamlit as st

st.title("MAC Lab")
st.markdown(
    """
An interactive lab for **average-reward actor-critic** and the **Multi-level Monte Carlo Actor-Critic (MAC)**
algorithm of Suttle, Bedi, Patel, Sadler, Koppel and Manocha (ICML 2023).

Build a grid world, train MAC and a vanilla actor-critic side by side on the same sample budget, and compare
what the learners estimate with the *exact* average reward J(θ), the optimum J*, the policy-gradient norm,
the critic's error and the mixing time of the chain the policy induces.
"""
)

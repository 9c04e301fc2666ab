"""Numbers the paper states in Sec. V, each with the sentence it comes from.

Source: Le-Tien & Albu-Schäffer, text conversion ``shared/paper/000_19ea388e6be06f65.txt``.
The RMSE bars of Figs. 8 and 10 are graphics: their heights are NOT legible in the text, only the
axis ranges are. Where the paper gives no number we store ``None`` and say so in the report;
nothing here is read off a plot by eye or invented.
"""

from __future__ import annotations

__all__ = ["PAPER", "paper_rmse_e_theta_deg", "NOT_LEGIBLE"]

NOT_LEGIBLE = "not legible in the paper (bar chart only)"

#: per experiment: quoted claims and numbers
PAPER: dict[str, dict] = {
    "fig3": {
        "quote": "It can be seen in figure 3 that the proposed controller 2 (the red curve) can superiorly "
                 "damp oscillations of the link torques.",
        # Fig. 3 axes: "4 4.1 4.2 4.3 4.4 −40 −30 −20 −10 0 10 20 30 40 time (s) τ1 ( N m )"
        "tau1_axis_Nm": (-40.0, 40.0),
    },
    "fig5": {
        "quote": "It can be seen that the controlled system with the controller 2 is very robust and keeps "
                 "stability against these disturbances.",
        # Fig. 5 axes: "13 14 15 16 17 −0.1 −0.05 0 0.05 0.1 eθ2 (d e g ) ... eθ3 (d e g )"
        "e_theta_axis_deg": (-0.1, 0.1),
    },
    "fig6": {
        "quote": "It can be seen that the controlled system with the controller 2 is very robust and keeps "
                 "stability against these disturbances.",
        # Fig. 6 axes: "13 14 15 16 17 18 −0.05 0 0.05 0.1 0.15 eθ2 (d eg ) ... −0.1 −0.05 0 0.05 0.1 0.15 eθ3"
        "e_theta_axis_deg": (-0.1, 0.15),
    },
    "fig7": {
        "quote": "For fast convergence of the estimated parameters in case of the adaptive controller 3, the "
                 "initial values of the estimated parameters are set to 100% of the identified value.",
        # Fig. 7 tick labels (as extracted, mapping to Φ̂₀/Φ̂₁/Φ̂₂ not stated in the text):
        # "ˆγ22 280 290", "ˆγ23 260 270", "ˆγ12 4761.4 4761.8", "ˆγ13 5019.7 5020.1",
        # "ˆγ02 265 275 280", "ˆγ03 246 250 256"
        "axis_ticks": {"gamma_2_joint2": (280, 290), "gamma_2_joint3": (260, 270),
                       "gamma_1_joint2": (4761.4, 4761.8), "gamma_1_joint3": (5019.7, 5020.1),
                       "gamma_0_joint2": (265, 280), "gamma_0_joint3": (246, 256)},
    },
    "fig8": {
        "quote": "in figure 8 one can see that the adaptive controller 3 (the red curve) with a RMSE value "
                 "(Root Mean Square Error)< 0.006 deg clearly achieves the best position accuracy in "
                 "comparison with the controller 1 and 2.",
        "rmse_e_theta_deg": {"pid": None, "cascaded": None, "adaptive": "< 0.006"},
        "adaptive_rmse_bound_deg": 0.006,
    },
    "fig9": {
        "quote": "controller 1 (PID) causes stronger oscillations and thus achieves worse dynamic behavior "
                 "than the proposed controllers 2 and 3",
    },
    "fig10": {
        "quote": "Whereas controllers 1 and 2 have a steady state error because of the coarsely modeled "
                 "friction torque and rigid body dynamics, the position error of the adaptive controller 3 "
                 "quickly converges to zero",
        # Fig. 10 RMSE bar axes: "R M S E (eθ 2 )( d eg ) 0 0.005 ... 0.03" (bar heights not legible)
        "rmse_axis_deg": (0.0, 0.03),
        "rmse_e_theta_deg": {"pid": None, "cascaded": None, "adaptive": None},
    },
}


def paper_rmse_e_theta_deg(exp_id: str, controller: str) -> str:
    """The paper's e_θ RMSE for a table cell: its number/claim as text, or why there is none.

    Parameters
    ----------
    exp_id : str
        Experiment id (``fig8``, ``fig10``).
    controller : str
        Controller name (``pid``, ``cascaded``, ``adaptive``, ...).
    """
    v = PAPER.get(exp_id, {}).get("rmse_e_theta_deg", {}).get(controller)
    return NOT_LEGIBLE if v is None else str(v)

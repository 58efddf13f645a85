// Frames, points and naming conventions used throughout RCVS.  This header holds no code; it is
// the single place where the notation is written down (see also docs/frames.md).
//
// Frames (right-handed, orthonormal) and points are single capitals:
//   N  inertial frame (Earth-centred inertial; z along Earth's spin axis, x to the vernal equinox).
//   H  Hill / LVLH frame of the target, origin at the target T:
//        x_H radial (from Earth's centre through T), z_H along the target's orbit normal
//        (orbital angular momentum), y_H = z_H × x_H (along-track, the direction of motion for a
//        circular orbit).
//   T  target body frame (held fixed in H: sigma_TH is a scenario constant).
//   B  ego body frame; the camera boresight is +x_B; the camera frame C coincides with B.
//   P  on-target pointing frame: x_P on the line of sight from the ego to the target, with the
//        roll about it fixed by the roll reference axis (guidance.roll_reference_H).
//   R  guidance reference frame tracked by the nominal controller (P with a shaped slew offset
//        that decays to zero; R = P after guidance.slew_time_s).
//
// Names:
//   x_XY_Z   quantity x of X relative to Y, in Z components: r_BT_H, omega_BN_B, sigma_BN.
//   dcm_XY   direction-cosine matrix that maps Y components to X components:
//              v_B = dcm_BN * v_N,  dcm_CN = dcm_CB * dcm_BN,  dcm_BN = MrpToDcm(sigma_BN).
//            Eigen's AngleAxis/Quaternion::toRotationMatrix() of "B's orientation in N" gives
//            dcm_NB = dcm_BN^T.
//   rPrime_BT_H   derivative taken in the frame H (the HCW velocity); rDot_* is inertial.
//   omegaDot_BN_B derivative of omega_BN_B's components.
//   Hat      unit vector only (lHat_TB_H).  Est/d modifiers for estimates and errors.
//
// Units are SI (m, s, rad, kg, N·m) unless a name ends in a unit (_deg, _px).
// Attitudes are MRPs (modified Rodrigues parameters), Schaub & Junkins [1] §3.8; the shadow set
// is used whenever |sigma| > 1.
//
// References
//   [1] H. Schaub, J. L. Junkins, Analytical Mechanics of Space Systems, 4th ed., AIAA, 2018.
//   [2] W. H. Clohessy, R. S. Wiltshire, Terminal guidance system for satellite rendezvous,
//       J. Aerospace Sci. 27(9), 1960.
//   [3] N. Rahimi et al., Robust Controller Synthesis for Vision-based Spacecraft Guidance and
//       Control, with the corrections listed in docs/theory.md § The paper's statements this
//       implementation corrects.
#pragma once

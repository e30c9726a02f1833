<?xml version="1.0"?>
<!--
  The autopilot of autopilot/ (autopilot.py, reference.py, lateral.py,
  longitudinal.py, pid.py) as a JSBSim system: the same laws, executed by
  JSBSim in C++ inside FGFDMExec::Run() instead of in Python between run()
  calls. tests/test_jsbsim_autopilot_system.py checks on real flights that
  every surface command, reference and saturation flag equals the Python
  autopilot's to 1e-9 when both see the same airframe states.

  How it is used (atm_dnf/dynamics/jsbsim_autopilot.py):
  - JSBSimModel copies this file into its private model folder with the marker
    THROTTLE_OUTPUTS filled in (one <output> per engine) and adds
    <system file="atm_autopilot"/> to the aircraft. Systems run before the
    aircraft's own flight_control channels, so a surface command acts in the
    frame it is computed, as when Python writes it before run().
  - After the trim it writes the parameters (atm-ap/gain, limit, trim, pid,
    frames-per-update, dt-s), starts the states (atm-ap/ref/*,
    atm-ap/bank-cmd-rad, the PID integrals) at the measured state, and sets
    atm-ap/engaged = 1. Until then nothing here executes (the trim is not
    disturbed).
  - At every planner tick it writes the three targets (atm-ap/target/*).

  Notation: a property written by a component and read by an earlier
  component of the same channel holds the previous update's value there; the
  order below is the order of the Python update, so every state is read
  before it is overwritten. Booleans are 0/1. Units: SI and radians; the
  JSBSim inputs are converted where they are read. wrap(a) to (-pi, pi] is
  fmod(a + pi, 2 pi), plus 2 pi if not positive, minus pi (pid.wrap_pi).
-->
<system name="atm_autopilot">

  <!-- Engagement, period and targets (written by Python). -->
  <property value="0">atm-ap/engaged</property>
  <property value="0">atm-ap/due</property>
  <property value="0">atm-ap/frame-phase</property>
  <property value="4">atm-ap/frames-per-update</property>
  <property value="0.0333333333333333">atm-ap/dt-s</property>
  <property value="0">atm-ap/target/speed-mps</property>
  <property value="0">atm-ap/target/gamma-rate-radps</property>
  <property value="0">atm-ap/target/course-rate-radps</property>

  <!-- Envelope limits (autopilot.types.AutopilotLimits). -->
  <property value="0">atm-ap/limit/min-speed-mps</property>
  <property value="0">atm-ap/limit/max-speed-mps</property>
  <property value="0">atm-ap/limit/max-accel-mps2</property>
  <property value="0">atm-ap/limit/max-bank-rad</property>
  <property value="0">atm-ap/limit/max-roll-rate-radps</property>
  <property value="0">atm-ap/limit/max-turn-rate-radps</property>
  <property value="0">atm-ap/limit/max-climb-rad</property>
  <property value="0">atm-ap/limit/max-descent-rad</property>
  <property value="0">atm-ap/limit/max-elevation-rate-radps</property>
  <property value="0">atm-ap/limit/max-course-error-rad</property>
  <property value="0">atm-ap/limit/max-gamma-error-rad</property>
  <property value="1">atm-ap/limit/gamma-soft-limit-s</property>
  <property value="0.05">atm-ap/limit/speed-protection-fraction</property>

  <!-- Gains (autopilot.types.AutopilotGains). -->
  <property value="0">atm-ap/gain/speed-kp</property>
  <property value="0">atm-ap/gain/speed-ki</property>
  <property value="0">atm-ap/gain/throttle-per-sin-gamma</property>
  <property value="0">atm-ap/gain/throttle-per-load-factor</property>
  <property value="0">atm-ap/gain/course-gain-ps</property>
  <property value="0">atm-ap/gain/bank-kp</property>
  <property value="0">atm-ap/gain/bank-ki</property>
  <property value="0">atm-ap/gain/bank-kd</property>
  <property value="0">atm-ap/gain/gamma-kp</property>
  <property value="0">atm-ap/gain/gamma-ki</property>
  <property value="0">atm-ap/gain/pitch-kp</property>
  <property value="0">atm-ap/gain/pitch-ki</property>
  <property value="0">atm-ap/gain/pitch-kd</property>
  <property value="0">atm-ap/gain/pitch-per-load-factor-rad</property>
  <property value="0">atm-ap/gain/beta-k</property>
  <property value="0">atm-ap/gain/yaw-damper-k</property>

  <!-- Trim point (autopilot.types.TrimPoint). -->
  <property value="0">atm-ap/trim/speed-mps</property>
  <property value="0">atm-ap/trim/gamma-rad</property>
  <property value="0">atm-ap/trim/alpha-rad</property>
  <property value="0">atm-ap/trim/throttle</property>
  <property value="0">atm-ap/trim/elevator</property>
  <property value="0">atm-ap/trim/aileron</property>
  <property value="0">atm-ap/trim/rudder</property>

  <!-- PID limits, derived from the trim and limits by Python as the PID objects are
       built in lateral.py and longitudinal.py. -->
  <property value="-1">atm-ap/pid/bank-out-min</property>
  <property value="1">atm-ap/pid/bank-out-max</property>
  <property value="0.3">atm-ap/pid/bank-integral-limit</property>
  <property value="0.05235987755982988">atm-ap/pid/bank-integration-band-rad</property>
  <property value="0">atm-ap/pid/gamma-out-min</property>
  <property value="0">atm-ap/pid/gamma-out-max</property>
  <property value="0">atm-ap/pid/gamma-integral-limit</property>
  <property value="-1">atm-ap/pid/pitch-out-min</property>
  <property value="1">atm-ap/pid/pitch-out-max</property>
  <property value="0.5">atm-ap/pid/pitch-integral-limit</property>
  <property value="0">atm-ap/pid/speed-out-min</property>
  <property value="1">atm-ap/pid/speed-out-max</property>
  <property value="1">atm-ap/pid/speed-integral-limit</property>

  <!-- States (started by Python at the measured state). -->
  <property value="0">atm-ap/ref/speed-mps</property>
  <property value="0">atm-ap/ref/gamma-rad</property>
  <property value="0">atm-ap/ref/course-rad</property>
  <property value="0">atm-ap/bank-cmd-rad</property>
  <property value="0">atm-ap/pid/bank-integral</property>
  <property value="0">atm-ap/pid/gamma-integral</property>
  <property value="0">atm-ap/pid/pitch-integral</property>
  <property value="0">atm-ap/pid/speed-integral</property>
  <property value="0">atm-ap/diag/non-finite</property>

  <!-- The scheduler runs every frame once engaged: the autopilot channel below runs on
       the frames where the phase is 0, i.e. frames 0, N, 2N, ... counted from the
       engagement (N = atm-ap/frames-per-update = 120 / autopilot_hz), the frames
       before which the Python autopilot runs. -->
  <channel name="atm-autopilot-scheduler" execute="atm-ap/engaged">
    <fcs_function name="atm-ap/due">
      <function><eq><p>atm-ap/frame-phase</p><v>0</v></eq></function>
    </fcs_function>
    <fcs_function name="atm-ap/frame-phase">
      <function><fmod><sum><p>atm-ap/frame-phase</p><v>1</v></sum>
        <p>atm-ap/frames-per-update</p></fmod></function>
    </fcs_function>
  </channel>

  <channel name="atm-autopilot" execute="atm-ap/due">

    <!-- ===== Measurements =====
         JSBSim runs Propagate before the systems and Auxiliary after them: the attitude
         (phi, theta) and body rates (p, q, r) read here are this frame's, airspeed, flight
         path, course and sideslip the previous frame's (one 1/120 s frame older). -->
    <fcs_function name="atm-ap/in/airspeed-mps">
      <function><product><p>velocities/vt-fps</p><v>0.3048</v></product></function>
    </fcs_function>
    <fcs_function name="atm-ap/in/v-floor-mps"> <!-- max(V, 1) -->
      <function><max><p>atm-ap/in/airspeed-mps</p><v>1</v></max></function>
    </fcs_function>

    <!-- ===== Reference (reference.py) ===== -->
    <!-- Speed: clip to the envelope, then move at no more than the acceleration limit. -->
    <fcs_function name="atm-ap/ref/speed-target-mps">
      <function><max><min><p>atm-ap/target/speed-mps</p><p>atm-ap/limit/max-speed-mps</p></min>
        <p>atm-ap/limit/min-speed-mps</p></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/speed-step-max-mps">
      <function><product><p>atm-ap/limit/max-accel-mps2</p><p>atm-ap/dt-s</p></product></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/speed-gap-mps"> <!-- v_target - speed_ref (previous) -->
      <function><difference><p>atm-ap/ref/speed-target-mps</p><p>atm-ap/ref/speed-mps</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/speed-mps">
      <function><sum><p>atm-ap/ref/speed-mps</p>
        <max><min><p>atm-ap/ref/speed-gap-mps</p><p>atm-ap/ref/speed-step-max-mps</p></min>
          <product><v>-1</v><p>atm-ap/ref/speed-step-max-mps</p></product></max>
      </sum></function>
    </fcs_function>

    <!-- Flight-path angle: rate limit softened near the angle limits, then angle limits. -->
    <fcs_function name="atm-ap/ref/gamma-rate-up-radps">
      <function><max><min>
        <quotient><difference><p>atm-ap/limit/max-climb-rad</p><p>atm-ap/ref/gamma-rad</p></difference>
          <p>atm-ap/limit/gamma-soft-limit-s</p></quotient>
        <p>atm-ap/limit/max-elevation-rate-radps</p></min>
        <product><v>0.1</v><p>atm-ap/limit/max-elevation-rate-radps</p></product></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/gamma-rate-down-radps">
      <function><max><min>
        <quotient><sum><p>atm-ap/limit/max-descent-rad</p><p>atm-ap/ref/gamma-rad</p></sum>
          <p>atm-ap/limit/gamma-soft-limit-s</p></quotient>
        <p>atm-ap/limit/max-elevation-rate-radps</p></min>
        <product><v>0.1</v><p>atm-ap/limit/max-elevation-rate-radps</p></product></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/gamma-rate-radps"> <!-- the clipped target rate -->
      <function><max><min><p>atm-ap/target/gamma-rate-radps</p><p>atm-ap/ref/gamma-rate-up-radps</p></min>
        <product><v>-1</v><p>atm-ap/ref/gamma-rate-down-radps</p></product></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/gamma-unleashed-rad">
      <function><max><min>
        <sum><p>atm-ap/ref/gamma-rad</p><product><p>atm-ap/ref/gamma-rate-radps</p><p>atm-ap/dt-s</p></product></sum>
        <p>atm-ap/limit/max-climb-rad</p></min>
        <product><v>-1</v><p>atm-ap/limit/max-descent-rad</p></product></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/gamma-rate-eff-radps"> <!-- the rate actually integrated -->
      <function><quotient><difference><p>atm-ap/ref/gamma-unleashed-rad</p><p>atm-ap/ref/gamma-rad</p></difference>
        <p>atm-ap/dt-s</p></quotient></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/gamma-lead-rad"> <!-- reference minus measured -->
      <function><difference><p>atm-ap/ref/gamma-unleashed-rad</p><p>flight-path/gamma-rad</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/gamma-rad"> <!-- leash on the measured flight-path angle -->
      <function><ifthen>
        <gt><abs><p>atm-ap/ref/gamma-lead-rad</p></abs><p>atm-ap/limit/max-gamma-error-rad</p></gt>
        <sum><p>flight-path/gamma-rad</p>
          <ifthen><lt><p>atm-ap/ref/gamma-lead-rad</p><v>0</v></lt>
            <product><v>-1</v><p>atm-ap/limit/max-gamma-error-rad</p></product>
            <p>atm-ap/limit/max-gamma-error-rad</p></ifthen></sum>
        <p>atm-ap/ref/gamma-unleashed-rad</p>
      </ifthen></function>
    </fcs_function>

    <!-- Course: rate limit, integrate, wrap, leash on the measured course. -->
    <fcs_function name="atm-ap/ref/course-rate-radps">
      <function><max><min><p>atm-ap/target/course-rate-radps</p><p>atm-ap/limit/max-turn-rate-radps</p></min>
        <product><v>-1</v><p>atm-ap/limit/max-turn-rate-radps</p></product></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/wrap/course-unleashed">
      <function><fmod><sum><p>atm-ap/ref/course-rad</p>
        <product><p>atm-ap/ref/course-rate-radps</p><p>atm-ap/dt-s</p></product><v>3.141592653589793</v></sum>
        <v>6.283185307179586</v></fmod></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/course-unleashed-rad">
      <function><difference><ifthen><le><p>atm-ap/wrap/course-unleashed</p><v>0</v></le>
        <sum><p>atm-ap/wrap/course-unleashed</p><v>6.283185307179586</v></sum>
        <p>atm-ap/wrap/course-unleashed</p></ifthen><v>3.141592653589793</v></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/wrap/course-lead"> <!-- wrap(reference - measured course) -->
      <function><fmod><sum><difference><p>atm-ap/ref/course-unleashed-rad</p><p>flight-path/psi-gt-rad</p></difference>
        <v>3.141592653589793</v></sum><v>6.283185307179586</v></fmod></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/course-lead-rad">
      <function><difference><ifthen><le><p>atm-ap/wrap/course-lead</p><v>0</v></le>
        <sum><p>atm-ap/wrap/course-lead</p><v>6.283185307179586</v></sum>
        <p>atm-ap/wrap/course-lead</p></ifthen><v>3.141592653589793</v></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/wrap/course-leashed"> <!-- wrap(measured +- max course error) -->
      <function><fmod><sum><p>flight-path/psi-gt-rad</p>
        <ifthen><lt><p>atm-ap/ref/course-lead-rad</p><v>0</v></lt>
          <product><v>-1</v><p>atm-ap/limit/max-course-error-rad</p></product>
          <p>atm-ap/limit/max-course-error-rad</p></ifthen>
        <v>3.141592653589793</v></sum><v>6.283185307179586</v></fmod></function>
    </fcs_function>
    <fcs_function name="atm-ap/ref/course-rad">
      <function><ifthen>
        <gt><abs><p>atm-ap/ref/course-lead-rad</p></abs><p>atm-ap/limit/max-course-error-rad</p></gt>
        <difference><ifthen><le><p>atm-ap/wrap/course-leashed</p><v>0</v></le>
          <sum><p>atm-ap/wrap/course-leashed</p><v>6.283185307179586</v></sum>
          <p>atm-ap/wrap/course-leashed</p></ifthen><v>3.141592653589793</v></difference>
        <p>atm-ap/ref/course-unleashed-rad</p>
      </ifthen></function>
    </fcs_function>

    <!-- ===== Flight-path target and speed protection (autopilot.py) ===== -->
    <fcs_function name="atm-ap/gamma-target-rad">
      <function><max><min><p>atm-ap/ref/gamma-rad</p><p>atm-ap/limit/max-climb-rad</p></min>
        <product><v>-1</v><p>atm-ap/limit/max-descent-rad</p></product></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/protect/allowed-low-rad">
      <!-- max_climb - span (min_speed - V) / (band min_speed) -->
      <function><difference><p>atm-ap/limit/max-climb-rad</p>
        <quotient><product>
            <sum><p>atm-ap/limit/max-climb-rad</p><p>atm-ap/limit/max-descent-rad</p></sum>
            <difference><p>atm-ap/limit/min-speed-mps</p><p>atm-ap/in/airspeed-mps</p></difference></product>
          <product><p>atm-ap/limit/speed-protection-fraction</p><p>atm-ap/limit/min-speed-mps</p></product>
        </quotient></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/protect/allowed-high-rad">
      <!-- -max_descent + span (V - max_speed) / (band max_speed) -->
      <function><difference>
        <quotient><product>
            <sum><p>atm-ap/limit/max-climb-rad</p><p>atm-ap/limit/max-descent-rad</p></sum>
            <difference><p>atm-ap/in/airspeed-mps</p><p>atm-ap/limit/max-speed-mps</p></difference></product>
          <product><p>atm-ap/limit/speed-protection-fraction</p><p>atm-ap/limit/max-speed-mps</p></product>
        </quotient><p>atm-ap/limit/max-descent-rad</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/protect/low">
      <function><and><lt><p>atm-ap/in/airspeed-mps</p><p>atm-ap/limit/min-speed-mps</p></lt>
        <gt><p>atm-ap/gamma-target-rad</p><p>atm-ap/protect/allowed-low-rad</p></gt></and></function>
    </fcs_function>
    <fcs_function name="atm-ap/protect/high">
      <function><and><gt><p>atm-ap/in/airspeed-mps</p><p>atm-ap/limit/max-speed-mps</p></gt>
        <lt><p>atm-ap/gamma-target-rad</p><p>atm-ap/protect/allowed-high-rad</p></lt></and></function>
    </fcs_function>
    <fcs_function name="atm-ap/gamma-cmd-rad">
      <function><ifthen><p>atm-ap/protect/low</p>
        <max><p>atm-ap/protect/allowed-low-rad</p><product><v>-1</v><p>atm-ap/limit/max-descent-rad</p></product></max>
        <ifthen><p>atm-ap/protect/high</p>
          <min><p>atm-ap/protect/allowed-high-rad</p><p>atm-ap/limit/max-climb-rad</p></min>
          <p>atm-ap/gamma-target-rad</p></ifthen>
      </ifthen></function>
    </fcs_function>

    <!-- ===== Lateral (lateral.py) ===== -->
    <fcs_function name="atm-ap/wrap/course-error">
      <function><fmod><sum><difference><p>atm-ap/ref/course-rad</p><p>flight-path/psi-gt-rad</p></difference>
        <v>3.141592653589793</v></sum><v>6.283185307179586</v></fmod></function>
    </fcs_function>
    <fcs_function name="atm-ap/lat/course-error-rad">
      <function><difference><ifthen><le><p>atm-ap/wrap/course-error</p><v>0</v></le>
        <sum><p>atm-ap/wrap/course-error</p><v>6.283185307179586</v></sum>
        <p>atm-ap/wrap/course-error</p></ifthen><v>3.141592653589793</v></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/lat/course-rate-wanted-radps">
      <function><sum><p>atm-ap/ref/course-rate-radps</p>
        <product><p>atm-ap/gain/course-gain-ps</p><p>atm-ap/lat/course-error-rad</p></product></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/lat/course-rate-cmd-radps">
      <function><max><min><p>atm-ap/lat/course-rate-wanted-radps</p><p>atm-ap/limit/max-turn-rate-radps</p></min>
        <product><v>-1</v><p>atm-ap/limit/max-turn-rate-radps</p></product></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/lat/bank-raw-rad">
      <!-- coordinated turn: atan2(V chi_dot cos(gamma) / g, max(V gamma_dot_ref / g + cos(gamma), 0.2)) -->
      <function><atan2>
        <quotient><product><p>atm-ap/in/v-floor-mps</p><p>atm-ap/lat/course-rate-cmd-radps</p>
          <cos><p>flight-path/gamma-rad</p></cos></product><v>9.80665</v></quotient>
        <max><sum><quotient><product><p>atm-ap/in/v-floor-mps</p><p>atm-ap/ref/gamma-rate-eff-radps</p></product>
          <v>9.80665</v></quotient><cos><p>flight-path/gamma-rad</p></cos></sum><v>0.2</v></max>
      </atan2></function>
    </fcs_function>
    <fcs_function name="atm-ap/lat/bank-limited-rad">
      <function><max><min><p>atm-ap/lat/bank-raw-rad</p><p>atm-ap/limit/max-bank-rad</p></min>
        <product><v>-1</v><p>atm-ap/limit/max-bank-rad</p></product></max></function>
    </fcs_function>
    <!-- Roll-rate limiter on the bank command. -->
    <fcs_function name="atm-ap/lat/bank-step-max-rad">
      <function><product><p>atm-ap/limit/max-roll-rate-radps</p><p>atm-ap/dt-s</p></product></function>
    </fcs_function>
    <fcs_function name="atm-ap/lat/bank-gap-rad">
      <function><difference><p>atm-ap/lat/bank-limited-rad</p><p>atm-ap/bank-cmd-rad</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/bank-cmd-rad">
      <function><sum><p>atm-ap/bank-cmd-rad</p>
        <max><min><p>atm-ap/lat/bank-gap-rad</p><p>atm-ap/lat/bank-step-max-rad</p></min>
          <product><v>-1</v><p>atm-ap/lat/bank-step-max-rad</p></product></max></sum></function>
    </fcs_function>

    <!-- Bank PID on the ailerons (pid.PID: conditional integration, integration band). -->
    <fcs_function name="atm-ap/pid/bank-error">
      <function><difference><p>atm-ap/bank-cmd-rad</p><p>attitude/phi-rad</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/bank-unclipped">
      <function><difference><sum><product><p>atm-ap/gain/bank-kp</p><p>atm-ap/pid/bank-error</p></product>
        <p>atm-ap/pid/bank-integral</p></sum>
        <product><p>atm-ap/gain/bank-kd</p><p>velocities/p-rad_sec</p></product></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/bank-integral">
      <function><ifthen>
        <or><and><ge><p>atm-ap/pid/bank-unclipped</p><p>atm-ap/pid/bank-out-max</p></ge>
              <gt><p>atm-ap/pid/bank-error</p><v>0</v></gt></and>
            <and><le><p>atm-ap/pid/bank-unclipped</p><p>atm-ap/pid/bank-out-min</p></le>
              <lt><p>atm-ap/pid/bank-error</p><v>0</v></lt></and>
            <ge><abs><p>atm-ap/pid/bank-error</p></abs><p>atm-ap/pid/bank-integration-band-rad</p></ge></or>
        <p>atm-ap/pid/bank-integral</p>
        <max><min><sum><p>atm-ap/pid/bank-integral</p>
            <product><p>atm-ap/gain/bank-ki</p><p>atm-ap/pid/bank-error</p><p>atm-ap/dt-s</p></product></sum>
          <p>atm-ap/pid/bank-integral-limit</p></min>
          <product><v>-1</v><p>atm-ap/pid/bank-integral-limit</p></product></max>
      </ifthen></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/bank-raw">
      <function><difference><sum><product><p>atm-ap/gain/bank-kp</p><p>atm-ap/pid/bank-error</p></product>
        <p>atm-ap/pid/bank-integral</p></sum>
        <product><p>atm-ap/gain/bank-kd</p><p>velocities/p-rad_sec</p></product></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/bank-output">
      <function><max><min><p>atm-ap/pid/bank-raw</p><p>atm-ap/pid/bank-out-max</p></min>
        <p>atm-ap/pid/bank-out-min</p></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/out/aileron-cmd-norm">
      <function><sum><p>atm-ap/trim/aileron</p><p>atm-ap/pid/bank-output</p></sum></function>
      <output>fcs/aileron-cmd-norm</output>
    </fcs_function>

    <!-- Rudder: sideslip and yaw rate beyond the coordinated-turn rate. -->
    <fcs_function name="atm-ap/lat/rudder-unclipped">
      <function><sum><difference><p>atm-ap/trim/rudder</p>
          <product><p>atm-ap/gain/beta-k</p><p>aero/beta-rad</p></product></difference>
        <product><p>atm-ap/gain/yaw-damper-k</p>
          <difference><p>velocities/r-rad_sec</p>
            <quotient><product><v>9.80665</v><sin><p>attitude/phi-rad</p></sin><cos><p>attitude/theta-rad</p></cos></product>
              <p>atm-ap/in/v-floor-mps</p></quotient></difference></product></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/out/rudder-cmd-norm">
      <function><max><min><p>atm-ap/lat/rudder-unclipped</p><v>1</v></min><v>-1</v></max></function>
      <output>fcs/rudder-cmd-norm</output>
    </fcs_function>

    <!-- ===== Longitudinal (longitudinal.py) ===== -->
    <fcs_function name="atm-ap/lon/cos-bank"> <!-- max(cos(bank), 0.2) -->
      <function><max><cos><p>attitude/phi-rad</p></cos><v>0.2</v></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/lon/pitch-ff-rad">
      <!-- gamma_t + alpha_trim + K_a (cos(gamma) / cphi (V_trim / V)^2 - 1) -->
      <function><sum><p>atm-ap/gamma-cmd-rad</p><p>atm-ap/trim/alpha-rad</p>
        <product><p>atm-ap/gain/pitch-per-load-factor-rad</p>
          <difference><product><quotient><cos><p>flight-path/gamma-rad</p></cos><p>atm-ap/lon/cos-bank</p></quotient>
            <pow><quotient><p>atm-ap/trim/speed-mps</p><p>atm-ap/in/v-floor-mps</p></quotient><v>2</v></pow></product>
            <v>1</v></difference></product></sum></function>
    </fcs_function>

    <!-- Flight-path PI -> pitch command (no D term, no integration band). -->
    <fcs_function name="atm-ap/pid/gamma-error">
      <function><difference><p>atm-ap/gamma-cmd-rad</p><p>flight-path/gamma-rad</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/gamma-unclipped">
      <function><sum><p>atm-ap/lon/pitch-ff-rad</p>
        <product><p>atm-ap/gain/gamma-kp</p><p>atm-ap/pid/gamma-error</p></product>
        <p>atm-ap/pid/gamma-integral</p></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/gamma-integral">
      <function><ifthen>
        <or><and><ge><p>atm-ap/pid/gamma-unclipped</p><p>atm-ap/pid/gamma-out-max</p></ge>
              <gt><p>atm-ap/pid/gamma-error</p><v>0</v></gt></and>
            <and><le><p>atm-ap/pid/gamma-unclipped</p><p>atm-ap/pid/gamma-out-min</p></le>
              <lt><p>atm-ap/pid/gamma-error</p><v>0</v></lt></and></or>
        <p>atm-ap/pid/gamma-integral</p>
        <max><min><sum><p>atm-ap/pid/gamma-integral</p>
            <product><p>atm-ap/gain/gamma-ki</p><p>atm-ap/pid/gamma-error</p><p>atm-ap/dt-s</p></product></sum>
          <p>atm-ap/pid/gamma-integral-limit</p></min>
          <product><v>-1</v><p>atm-ap/pid/gamma-integral-limit</p></product></max>
      </ifthen></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/gamma-raw">
      <function><sum><p>atm-ap/lon/pitch-ff-rad</p>
        <product><p>atm-ap/gain/gamma-kp</p><p>atm-ap/pid/gamma-error</p></product>
        <p>atm-ap/pid/gamma-integral</p></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/lon/pitch-cmd-rad">
      <function><max><min><p>atm-ap/pid/gamma-raw</p><p>atm-ap/pid/gamma-out-max</p></min>
        <p>atm-ap/pid/gamma-out-min</p></max></function>
    </fcs_function>

    <!-- Pitch PID -> elevator; D on the pitch rate beyond a steady turn's g sin^2(phi) / (V cphi). -->
    <fcs_function name="atm-ap/pid/pitch-error">
      <function><difference><p>atm-ap/lon/pitch-cmd-rad</p><p>attitude/theta-rad</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/pitch-rate">
      <function><difference><p>velocities/q-rad_sec</p>
        <quotient><product><v>9.80665</v><sin><p>attitude/phi-rad</p></sin><sin><p>attitude/phi-rad</p></sin></product>
          <product><p>atm-ap/in/v-floor-mps</p><p>atm-ap/lon/cos-bank</p></product></quotient></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/pitch-unclipped">
      <function><difference><sum><product><p>atm-ap/gain/pitch-kp</p><p>atm-ap/pid/pitch-error</p></product>
        <p>atm-ap/pid/pitch-integral</p></sum>
        <product><p>atm-ap/gain/pitch-kd</p><p>atm-ap/pid/pitch-rate</p></product></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/pitch-integral">
      <function><ifthen>
        <or><and><ge><p>atm-ap/pid/pitch-unclipped</p><p>atm-ap/pid/pitch-out-max</p></ge>
              <gt><p>atm-ap/pid/pitch-error</p><v>0</v></gt></and>
            <and><le><p>atm-ap/pid/pitch-unclipped</p><p>atm-ap/pid/pitch-out-min</p></le>
              <lt><p>atm-ap/pid/pitch-error</p><v>0</v></lt></and></or>
        <p>atm-ap/pid/pitch-integral</p>
        <max><min><sum><p>atm-ap/pid/pitch-integral</p>
            <product><p>atm-ap/gain/pitch-ki</p><p>atm-ap/pid/pitch-error</p><p>atm-ap/dt-s</p></product></sum>
          <p>atm-ap/pid/pitch-integral-limit</p></min>
          <product><v>-1</v><p>atm-ap/pid/pitch-integral-limit</p></product></max>
      </ifthen></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/pitch-raw">
      <function><difference><sum><product><p>atm-ap/gain/pitch-kp</p><p>atm-ap/pid/pitch-error</p></product>
        <p>atm-ap/pid/pitch-integral</p></sum>
        <product><p>atm-ap/gain/pitch-kd</p><p>atm-ap/pid/pitch-rate</p></product></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/pitch-output">
      <function><max><min><p>atm-ap/pid/pitch-raw</p><p>atm-ap/pid/pitch-out-max</p></min>
        <p>atm-ap/pid/pitch-out-min</p></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/out/elevator-cmd-norm"> <!-- +elevator = nose down -->
      <function><difference><p>atm-ap/trim/elevator</p><p>atm-ap/pid/pitch-output</p></difference></function>
      <output>fcs/elevator-cmd-norm</output>
    </fcs_function>

    <!-- Speed PI -> throttle, with flight-path and turn feed-forward. -->
    <fcs_function name="atm-ap/pid/speed-error">
      <function><difference><p>atm-ap/ref/speed-mps</p><p>atm-ap/in/airspeed-mps</p></difference></function>
    </fcs_function>
    <fcs_function name="atm-ap/lon/throttle-ff">
      <function><sum>
        <product><p>atm-ap/gain/throttle-per-sin-gamma</p>
          <difference><sin><p>atm-ap/gamma-cmd-rad</p></sin><sin><p>atm-ap/trim/gamma-rad</p></sin></difference></product>
        <product><p>atm-ap/gain/throttle-per-load-factor</p>
          <difference><quotient><v>1</v><product><p>atm-ap/lon/cos-bank</p><p>atm-ap/lon/cos-bank</p></product></quotient>
            <v>1</v></difference></product></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/speed-unclipped">
      <function><sum><p>atm-ap/lon/throttle-ff</p>
        <product><p>atm-ap/gain/speed-kp</p><p>atm-ap/pid/speed-error</p></product>
        <p>atm-ap/pid/speed-integral</p></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/speed-integral">
      <function><ifthen>
        <or><and><ge><p>atm-ap/pid/speed-unclipped</p><p>atm-ap/pid/speed-out-max</p></ge>
              <gt><p>atm-ap/pid/speed-error</p><v>0</v></gt></and>
            <and><le><p>atm-ap/pid/speed-unclipped</p><p>atm-ap/pid/speed-out-min</p></le>
              <lt><p>atm-ap/pid/speed-error</p><v>0</v></lt></and></or>
        <p>atm-ap/pid/speed-integral</p>
        <max><min><sum><p>atm-ap/pid/speed-integral</p>
            <product><p>atm-ap/gain/speed-ki</p><p>atm-ap/pid/speed-error</p><p>atm-ap/dt-s</p></product></sum>
          <p>atm-ap/pid/speed-integral-limit</p></min>
          <product><v>-1</v><p>atm-ap/pid/speed-integral-limit</p></product></max>
      </ifthen></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/speed-raw">
      <function><sum><p>atm-ap/lon/throttle-ff</p>
        <product><p>atm-ap/gain/speed-kp</p><p>atm-ap/pid/speed-error</p></product>
        <p>atm-ap/pid/speed-integral</p></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/pid/speed-output">
      <function><max><min><p>atm-ap/pid/speed-raw</p><p>atm-ap/pid/speed-out-max</p></min>
        <p>atm-ap/pid/speed-out-min</p></max></function>
    </fcs_function>
    <fcs_function name="atm-ap/out/throttle-cmd-norm">
      <function><sum><p>atm-ap/trim/throttle</p><p>atm-ap/pid/speed-output</p></sum></function>
      <!-- THROTTLE_OUTPUTS -->
    </fcs_function>

    <!-- ===== Diagnostics (autopilot.AutopilotDiagnostics) ===== -->
    <!-- The saturation flags, from the values stored above (as reference.py, lateral.py,
         longitudinal.py and pid.py set ``saturated``): envelope = a speed, acceleration,
         flight-path rate, leash, turn-rate or bank limit or the speed protection shaped the
         targets; control = the roll-rate limiter or a PID output limit was active. -->
    <fcs_function name="atm-ap/diag/envelope-saturated">
      <function><or>
        <nq><p>atm-ap/ref/speed-target-mps</p><p>atm-ap/target/speed-mps</p></nq>
        <gt><abs><p>atm-ap/ref/speed-gap-mps</p></abs><p>atm-ap/ref/speed-step-max-mps</p></gt>
        <nq><p>atm-ap/ref/gamma-rate-radps</p><p>atm-ap/target/gamma-rate-radps</p></nq>
        <gt><abs><p>atm-ap/ref/gamma-lead-rad</p></abs><p>atm-ap/limit/max-gamma-error-rad</p></gt>
        <nq><p>atm-ap/ref/course-rate-radps</p><p>atm-ap/target/course-rate-radps</p></nq>
        <gt><abs><p>atm-ap/ref/course-lead-rad</p></abs><p>atm-ap/limit/max-course-error-rad</p></gt>
        <nq><p>atm-ap/lat/course-rate-cmd-radps</p><p>atm-ap/lat/course-rate-wanted-radps</p></nq>
        <nq><p>atm-ap/lat/bank-limited-rad</p><p>atm-ap/lat/bank-raw-rad</p></nq>
        <p>atm-ap/protect/low</p><p>atm-ap/protect/high</p>
      </or></function>
    </fcs_function>
    <fcs_function name="atm-ap/diag/control-saturated">
      <function><or>
        <gt><abs><p>atm-ap/lat/bank-gap-rad</p></abs><p>atm-ap/lat/bank-step-max-rad</p></gt>
        <nq><p>atm-ap/pid/bank-output</p><p>atm-ap/pid/bank-raw</p></nq>
        <nq><p>atm-ap/lon/pitch-cmd-rad</p><p>atm-ap/pid/gamma-raw</p></nq>
        <nq><p>atm-ap/pid/pitch-output</p><p>atm-ap/pid/pitch-raw</p></nq>
        <nq><p>atm-ap/pid/speed-output</p><p>atm-ap/pid/speed-raw</p></nq>
      </or></function>
    </fcs_function>
    <!-- JSBSim's min and max drop a NaN argument, so a clip would hide a NaN gain or
         state: the unclipped values are summed and the sum tested (NaN != NaN). -->
    <fcs_function name="atm-ap/diag/check-sum">
      <function><sum><p>atm-ap/ref/speed-mps</p><p>atm-ap/ref/gamma-rad</p><p>atm-ap/ref/course-rad</p>
        <p>atm-ap/lat/bank-raw-rad</p><p>atm-ap/bank-cmd-rad</p><p>atm-ap/pid/bank-raw</p>
        <p>atm-ap/lat/rudder-unclipped</p><p>atm-ap/pid/gamma-raw</p><p>atm-ap/pid/pitch-raw</p>
        <p>atm-ap/pid/speed-raw</p></sum></function>
    </fcs_function>
    <fcs_function name="atm-ap/diag/non-finite">
      <function><or><nq><p>atm-ap/diag/check-sum</p><p>atm-ap/diag/check-sum</p></nq>
        <gt><abs><p>atm-ap/diag/check-sum</p></abs><v>1e300</v></gt></or></function>
    </fcs_function>

  </channel>
</system>

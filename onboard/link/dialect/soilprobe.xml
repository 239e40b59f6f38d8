<?xml version="1.0"?>
<mavlink>
  <!-- soilprobe private dialect: impact-penetrometer sample batches, soil reports, drop command.
       The source of onboard/link/dialect/soilprobe.py (python -m onboard.link.generate).
       common.xml, standard.xml and minimal.xml beside this file are copies of pymavlink 2.4.50's.

       ID range: messages 59800 - 59809, commands 59800 - 59809.
       Why: every message id and MAV_CMD value in pymavlink's all.xml and in each dialect XML it ships
       lies outside 52100 - 60000 (all.xml: "Next range to allocate: 52100 - ? < 60000"; official
       allocation grows upward from 52100 in blocks of 100). 59800 sits near the top of that gap, far
       from the allocation front, is > 255 (MAVLink 2 only, as intended) and < 65536, so tools that
       keep message ids or COMMAND_LONG.command in 16 bits still work. Commands use the same numbers as
       the messages, as storm32, AVSSUAS and csAirLink do; common.xml reserves commands 0 - 39999. -->
  <include>common.xml</include>
  <enums>
    <enum name="SOILPROBE_SOIL_CLASS">
      <description>Soil class of one impact (SoilReport.soil_class).</description>
      <entry value="0" name="SOILPROBE_SOIL_CLASS_UNKNOWN">
        <description>Not classified.</description>
      </entry>
      <entry value="1" name="SOILPROBE_SOIL_CLASS_FRICTIONAL">
        <description>Frictional soil (sand, silt): strength from the friction angle.</description>
      </entry>
      <entry value="2" name="SOILPROBE_SOIL_CLASS_COHESIVE">
        <description>Cohesive soil (clay): strength from cohesion.</description>
      </entry>
      <entry value="3" name="SOILPROBE_SOIL_CLASS_GRAVEL">
        <description>Gravel: deceleration spikes from single grains.</description>
      </entry>
      <entry value="4" name="SOILPROBE_SOIL_CLASS_MIXED">
        <description>Mixed or layered soil.</description>
      </entry>
    </enum>
    <enum name="SOILPROBE_REPORT_FLAGS" bitmask="true">
      <description>Conditions of one impact's report that a ground station must show.</description>
      <entry value="1" name="SOILPROBE_REPORT_FLAGS_SATURATED">
        <description>The accelerometer saturated during the impact.</description>
      </entry>
      <entry value="2" name="SOILPROBE_REPORT_FLAGS_SAMPLES_MISSING">
        <description>Samples were lost inside the impact window (see missing_samples).</description>
      </entry>
      <entry value="4" name="SOILPROBE_REPORT_FLAGS_NO_REST">
        <description>No rest window after the stop.</description>
      </entry>
      <entry value="8" name="SOILPROBE_REPORT_FLAGS_REBOUND">
        <description>The probe rebounded.</description>
      </entry>
      <entry value="16" name="SOILPROBE_REPORT_FLAGS_FIT_POOR">
        <description>The model fit is poor (see fit_rms_g).</description>
      </entry>
      <entry value="32" name="SOILPROBE_REPORT_FLAGS_LOW_CONFIDENCE_CLASS">
        <description>The soil class has low confidence.</description>
      </entry>
      <entry value="64" name="SOILPROBE_REPORT_FLAGS_DEGRADED">
        <description>The analysis ran in a degraded mode.</description>
      </entry>
      <entry value="128" name="SOILPROBE_REPORT_FLAGS_MODEL_MISFIT">
        <description>Structure is left in the fit residual: the homogeneous model does not explain the trace.</description>
      </entry>
      <entry value="256" name="SOILPROBE_REPORT_FLAGS_LAYERED">
        <description>Two layers explain the trace markedly better than one.</description>
      </entry>
      <entry value="512" name="SOILPROBE_REPORT_FLAGS_PRELIMINARY">
        <description>An early report (class, impact velocity, depth, peak, quick-fit soil without intervals); the full report of the same impact follows.</description>
      </entry>
      <entry value="2147483648" name="SOILPROBE_REPORT_FLAGS_OTHER">
        <description>A condition this dialect version has no bit for.</description>
      </entry>
    </enum>
    <enum name="SOILPROBE_BATCH_FLAGS" bitmask="true">
      <description>Conditions of one sample batch.</description>
      <entry value="1" name="SOILPROBE_BATCH_FLAGS_SATURATED">
        <description>At least one sample of this batch is clipped at the sensor's range.</description>
      </entry>
      <entry value="2" name="SOILPROBE_BATCH_FLAGS_TIME_RESYNC">
        <description>The board's sample clock was stepped before this batch: do not bridge a gap to the previous batch by time.</description>
      </entry>
    </enum>
    <enum name="MAV_CMD">
      <entry value="59800" name="MAV_CMD_SOILPROBE_DROP_PRESET" hasLocation="false" isDestination="false">
        <description>Drop the probe into a preset soil (simulated probe boards and test rigs). The board answers COMMAND_ACK: ACCEPTED and then streams the impact's samples, DENIED if busy, FAILED if the preset index is unknown.</description>
        <param index="1" label="Preset" minValue="0" increment="1">Index of the soil preset (0-based, in the board's preset list).</param>
        <param index="2" label="Velocity" units="m/s" minValue="0">Impact velocity; 0 or NaN: the preset's own velocity.</param>
        <param index="3" label="Gravity" units="m/s/s" minValue="0">Gravity; 0 or NaN: the preset's own gravity.</param>
        <param index="4" reserved="true" default="0"/>
        <param index="5" reserved="true" default="0"/>
        <param index="6" reserved="true" default="0"/>
        <param index="7" reserved="true" default="0"/>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="59800" name="SOILPROBE_SAMPLE_BATCH">
      <description>Consecutive accelerometer samples of one sensor, packed as int16 counts. Value of sample i: samples[i] * scale (m/s/s), specific force along the probe axis, positive toward the tail (+g at rest upright); time of sample i: time_usec + i * 1e6 / rate (us).</description>
      <field type="uint64_t" name="time_usec" units="us">Sensor time of the first sample (board clock, monotonic).</field>
      <field type="uint16_t" name="seq">Batch sequence number per sensor, +1 per batch, wraps at 65536. Gaps mean lost batches.</field>
      <field type="uint16_t" name="sensor_id" instance="true">Sensor (accelerometer) id on the board, 0-based.</field>
      <field type="uint16_t" name="flags" enum="SOILPROBE_BATCH_FLAGS" display="bitmask">Batch conditions.</field>
      <field type="uint16_t" name="count">Number of valid samples in samples[] (1 - 115); the rest is zero.</field>
      <field type="float" name="rate" units="Hz">Sample rate.</field>
      <field type="float" name="scale">Value of one count in m/s/s.</field>
      <field type="int16_t[115]" name="samples">Samples in counts; the first count entries are valid. Last on the wire (every other field is at least 2 bytes wide), so MAVLink 2 cuts the zeros of a partial batch.</field>
    </message>
    <message id="59801" name="SOILPROBE_SOIL_REPORT">
      <description>Everything the onboard analysis says about one impact, in one frame. NaN where a quantity does not apply or is not known.</description>
      <field type="uint32_t" name="impact_id">Impact number, counting up from 1 per service run.</field>
      <field type="uint64_t" name="t_contact_us" units="us">Sensor time of contact.</field>
      <field type="uint8_t" name="soil_class" enum="SOILPROBE_SOIL_CLASS">Soil class.</field>
      <field type="float" name="class_confidence">Confidence of the class, 0 - 1.</field>
      <field type="float" name="impact_velocity" units="m/s">Velocity at contact.</field>
      <field type="float" name="penetration_depth" units="m">Depth of the tip at the stop.</field>
      <field type="float" name="peak_decel_g">Peak deceleration in units of standard gravity (9.80665 m/s/s).</field>
      <field type="float" name="duration" units="s">Time from contact to stop.</field>
      <field type="float" name="rho0" units="kg/m^3">Initial (in situ) bulk density.</field>
      <field type="float" name="rho_f" units="kg/m^3">Density of the compacted zone.</field>
      <field type="float" name="beta">Compaction ratio beta of the penetration model.</field>
      <field type="float" name="fractional_density">rho_f over the solid grain density.</field>
      <field type="float" name="sigma_c" units="Pa">Soil strength sigma_c.</field>
      <field type="float" name="phi" units="deg">Friction angle.</field>
      <field type="float" name="grain_size" units="mm">Grain size.</field>
      <field type="float" name="cbr" units="%">California bearing ratio.</field>
      <field type="float" name="resilient_modulus" units="MPa">Resilient modulus.</field>
      <field type="float" name="fit_rms_g">RMS residual of the model fit in units of standard gravity.</field>
      <field type="uint32_t" name="flags" enum="SOILPROBE_REPORT_FLAGS" display="bitmask">Report conditions.</field>
      <field type="uint32_t" name="missing_samples">Samples lost inside the impact window.</field>
      <field type="float" name="rho0_lo" units="kg/m^3">90 % interval of rho0, lower bound.</field>
      <field type="float" name="rho0_hi" units="kg/m^3">90 % interval of rho0, upper bound.</field>
      <field type="float" name="rho_f_lo" units="kg/m^3">90 % interval of rho_f, lower bound.</field>
      <field type="float" name="rho_f_hi" units="kg/m^3">90 % interval of rho_f, upper bound.</field>
      <field type="float" name="beta_lo">90 % interval of beta, lower bound.</field>
      <field type="float" name="beta_hi">90 % interval of beta, upper bound.</field>
      <field type="float" name="sigma_c_lo" units="Pa">90 % interval of sigma_c, lower bound.</field>
      <field type="float" name="sigma_c_hi" units="Pa">90 % interval of sigma_c, upper bound.</field>
      <field type="float" name="phi_lo" units="deg">90 % interval of phi, lower bound.</field>
      <field type="float" name="phi_hi" units="deg">90 % interval of phi, upper bound.</field>
      <field type="float" name="fractional_density_lo">90 % interval of fractional_density, lower bound.</field>
      <field type="float" name="fractional_density_hi">90 % interval of fractional_density, upper bound.</field>
      <field type="float" name="cbr_lo" units="%">90 % interval of cbr, lower bound.</field>
      <field type="float" name="cbr_hi" units="%">90 % interval of cbr, upper bound.</field>
      <field type="char[16]" name="model_version">Model version, ASCII, NUL-padded.</field>
      <extensions/>
      <field type="uint8_t" name="report_version">Version of this message's layout: 2 with the field outputs below, 3 with the intervals and the gain after them. A version-1 sender leaves it out (a receiver reads 0): the fields after it are then unknown, not zero; a version-2 sender leaves the version-3 fields out (zeros), unknown too.</field>
      <field type="uint8_t" name="profile_chunks">SOILPROBE_DEPTH_PROFILE frames that follow for this impact (0: none).</field>
      <field type="float" name="q_dyn_max" units="Pa">Dynamic bearing capacity q_dyn = F_soil / A(z), its maximum below the cone length.</field>
      <field type="float" name="q_sbc_max" units="Pa">Quasi-static bearing capacity q_sbc = q_dyn / f_SR, its maximum below the cone length.</field>
      <field type="float" name="depth_at_q_sbc_max" units="m">Tip depth of q_sbc_max.</field>
      <field type="float" name="s_u_max" units="Pa">Undrained shear strength s_u = (q_sbc - sigma_v0) / N_kt, its maximum.</field>
      <field type="float" name="relative_density_max" units="%">Relative density of a sand from the q_sbc profile (Jamiolkowski et al.), its maximum.</field>
      <field type="float" name="relative_density_albatal" units="%">Relative density of a sand from the peak deceleration (Albatal et al.).</field>
      <field type="float" name="q_white_max" units="Pa">Equivalent static resistance of a sand (White et al. 2018), its maximum; NaN unless configured.</field>
      <field type="float" name="firmness_factor">Firmness factor a_max / (g t_p v_i) (Mulukutla et al. 2011), in 1/m.</field>
      <field type="float" name="tilt_impact" units="deg">Tilt of the probe axis from the vertical at impact.</field>
      <field type="float" name="tilt_rest" units="deg">Tilt of the probe axis from the vertical at rest after the stop.</field>
      <field type="float" name="impact_velocity_lo" units="m/s">90 % interval of impact_velocity, lower bound (version 3).</field>
      <field type="float" name="impact_velocity_hi" units="m/s">90 % interval of impact_velocity, upper bound (version 3).</field>
      <field type="float" name="penetration_depth_lo" units="m">90 % interval of penetration_depth, lower bound (version 3).</field>
      <field type="float" name="penetration_depth_hi" units="m">90 % interval of penetration_depth, upper bound (version 3).</field>
      <field type="float" name="t_contact_lo" units="s">90 % interval of the contact time, lower bound, relative to t_contact_us (version 3).</field>
      <field type="float" name="t_contact_hi" units="s">90 % interval of the contact time, upper bound, relative to t_contact_us (version 3).</field>
      <field type="float" name="grain_size_lo" units="mm">90 % interval of grain_size, lower bound (version 3).</field>
      <field type="float" name="grain_size_hi" units="mm">90 % interval of grain_size, upper bound (version 3).</field>
      <field type="float" name="resilient_modulus_lo" units="MPa">90 % interval of resilient_modulus, lower bound (version 3).</field>
      <field type="float" name="resilient_modulus_hi" units="MPa">90 % interval of resilient_modulus, upper bound (version 3).</field>
      <field type="float" name="accel_gain">Gain the analysis read the samples with, relative to their calibration (1: as calibrated), from the probe file or the quiet segments and the penetration (version 3).</field>
      <field type="float" name="accel_gain_lo">90 % interval of accel_gain, lower bound (version 3).</field>
      <field type="float" name="accel_gain_hi">90 % interval of accel_gain, upper bound (version 3).</field>
    </message>
    <message id="59802" name="SOILPROBE_DEPTH_PROFILE">
      <description>Bearing and strength profiles of one impact at fixed depth steps, sent after its SOILPROBE_SOIL_REPORT, 20 depths per frame (chunk_index 0 .. chunk_count - 1). Entry i of a frame is at tip depth (first_index + i + 1) * depth_step.</description>
      <field type="uint32_t" name="impact_id">Impact number, as in SOILPROBE_SOIL_REPORT.</field>
      <field type="float" name="depth_step" units="m">Depth step of the profile.</field>
      <field type="uint16_t" name="first_index">Index (0-based) of this frame's first depth in the whole profile.</field>
      <field type="uint16_t" name="total">Depths in the whole profile.</field>
      <field type="uint8_t" name="chunk_index">This frame's number, 0-based.</field>
      <field type="uint8_t" name="chunk_count">Frames of this profile.</field>
      <field type="uint8_t" name="count">Valid entries in the arrays (1 - 20); the rest is 0.</field>
      <field type="float[20]" name="q_dyn" units="Pa">Dynamic bearing capacity q_dyn at each depth; NaN unknown.</field>
      <field type="float[20]" name="q_sbc" units="Pa">Quasi-static bearing capacity q_sbc at each depth; NaN unknown.</field>
      <field type="float[20]" name="s_u" units="Pa">Undrained shear strength s_u at each depth; NaN unknown.</field>
    </message>
  </messages>
</mavlink>

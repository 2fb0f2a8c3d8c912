# semsafe-conformance end to end (label "conformance"). RUN_SERIAL: the timing run must not share
# the two cores with the rest of the suite.
if(NOT TARGET semsafe-conformance)
  message(STATUS "tests/conformance: semsafe-conformance not built (SEMSAFE_WITH_CONFORMANCE=OFF), conformance tests skipped")
  return()
endif()
set(_tool $<TARGET_FILE:semsafe-conformance>)
set(_check ${CMAKE_CURRENT_SOURCE_DIR}/check_certificate.cmake)
set(_out ${CMAKE_CURRENT_BINARY_DIR})

# The quick certificate (shortened for CI: 40 s of RT loop, 4 s Table 4 runs). On a shared CI
# virtual machine two timing thresholds are properties of the platform, not of the code: the 100 µs
# p99.9 compute target (checked here as the step's thread CPU time against the 1000 µs step budget
# instead: the wall-clock p99.9 reached 1649 µs with 7.2 % hypervisor steal on the control CPU
# while the CPU-time p99.9 was 586 µs, no other test running) and single steps whose
# thread CPU time includes time the hypervisor took (measured: 9 in 10 minutes, up to 2.7 ms, at
# 0 QP iterations; under a loaded host 10 in 40 s, 1.2–3.9 ms each, again at 0 QP iterations), so
# this entry allows step-caused misses on up to 0.25 % of the 20 000 cycles (50) — an overrun on
# every 250th step, as --inject-overrun-us injects it, would be 80 and fail; the injected-overrun
# test below proves that real overruns are counted. The full run (README) certifies the defaults.
if(NOT SEMSAFE_SANITIZED_TESTS)
  set(_quick_thresholds "--threshold;compute_cpu_p99_9_us=1000;--threshold;deadline_misses_step=50")
  set(_quick_zero "step_allocations;step_page_faults")
  set(_inject_seconds 3)
else()
  # Under ASan + UBSan a step takes ≈ 3 ms of CPU (measured: p99.9 3056 µs), longer than its 1 ms
  # budget, and the sanitizer runtime's own lazily mapped shadow and fake stacks fault pages inside
  # the step (188 in 40 s). Those three thresholds describe the Release build (asserted there on
  # every CI run); here the certificate gates on what the sanitizer build can show: zero heap
  # allocations in the step (counted through the sanitizer's hooks) and zero violations of every
  # category in the RT loop and in Table 4.
  set(_quick_thresholds "--threshold;compute_cpu_p99_9_us=off;--threshold;deadline_misses_step=off;--threshold;step_page_faults=off")
  set(_quick_zero "step_allocations")
  set(_inject_seconds 6)  # the loop runs ≈ 160 cycles/s there: ≥ 500 measured cycles
endif()
add_test(NAME conformance_quick COMMAND ${CMAKE_COMMAND}
  -DTOOL=${_tool} -DOUT=${_out}/quick -DEXPECT=pass -DPLOTS=ON
  "-DARGS=--quick;--duration;40;--table4-seconds;4;--threshold;compute_p99_9_us=off;${_quick_thresholds}"
  "-DEXPECT_ZERO=${_quick_zero}"
  -P ${_check})

# A deliberate allocation inside the step must be seen and fail the certificate.
add_test(NAME conformance_inject_allocation COMMAND ${CMAKE_COMMAND}
  -DTOOL=${_tool} -DOUT=${_out}/inject_alloc -DEXPECT=fail
  "-DARGS=--duration;${_inject_seconds};--table4-seconds;1;--no-plots;--inject-allocation;--threshold;compute_p99_9_us=off"
  "-DEXPECT_POSITIVE=step_allocations" -DEXPECT_FAILED=step_allocations
  -P ${_check})

# A deliberate 3 ms overrun inside the step must count as a step-caused deadline miss and fail.
add_test(NAME conformance_inject_overrun COMMAND ${CMAKE_COMMAND}
  -DTOOL=${_tool} -DOUT=${_out}/inject_overrun -DEXPECT=fail
  "-DARGS=--duration;${_inject_seconds};--table4-seconds;1;--no-plots;--inject-overrun-us;3000;--threshold;compute_p99_9_us=off"
  "-DEXPECT_POSITIVE=deadline_misses_step" "-DEXPECT_ZERO=step_allocations" -DEXPECT_FAILED=deadline_misses_step
  -P ${_check})

set_tests_properties(conformance_quick conformance_inject_allocation conformance_inject_overrun PROPERTIES
  LABELS "conformance" RUN_SERIAL TRUE TIMEOUT 300)

semsafe_add_test(conformance_scenario_test SOURCES scenario_test.cpp LIBS semsafe_conformance_lib LABELS conformance)
# The Episode's filter under test (the C ABI) against a plain C++ CellFilter loop: equal command digests.
semsafe_add_test(conformance_capi_episode_test SOURCES capi_episode_test.cpp LIBS semsafe_conformance_lib LABELS conformance)
# The coverage holes the independent judge found, each shown with the filter blind to it and closed.
semsafe_add_test(conformance_judge_holes_test SOURCES judge_holes_test.cpp LIBS semsafe_conformance_lib LABELS conformance)

# semsafe-soak: 250 seeds × both levels = 500 randomized adversarial episodes in nine families,
# judged by the independent judge (≈ 2.5 min on 2 cores); fails on any silent violation. Under the
# sanitizers a tenth (they check memory and UB, not statistics).
if(NOT SEMSAFE_SANITIZED_TESTS)
  set(_soak_seeds 250)
else()
  set(_soak_seeds 25)
endif()
add_test(NAME soak_judged COMMAND $<TARGET_FILE:semsafe-soak> --episodes ${_soak_seeds} --level both --seed 1 --jobs 2
                                  --out ${_out}/soak --fail-on silent)
set_tests_properties(soak_judged PROPERTIES LABELS "conformance;soak" TIMEOUT 1800 COST 300)  # the longest: started first
# A plant that is not the model (masses ×0.8–1.2, 0–1.5 kg payload, friction, delay) at the torque
# level with the model error declared to the filter (its disturbance observer and margin): the
# judge must find no violation at all.
add_test(NAME soak_model_mismatch_torque COMMAND $<TARGET_FILE:semsafe-soak> --family model_mismatch --seed 40000 --episodes 20
                                  --level torque --jobs 2 --no-traces --out ${_out}/soak_model_mismatch --fail-on violations)
set_tests_properties(soak_model_mismatch_torque PROPERTIES LABELS "conformance;soak" TIMEOUT 600 COST 40)
# Regression episodes the soak found, each judged with --fail-on violations: the UR5e's jug carried
# over a cup the UR10e holds (the rule's region moves with the other arm: 338 silent steps, 10 cm
# into the prism, before the region rows followed the holder).
add_test(NAME soak_regression_held_region COMMAND $<TARGET_FILE:semsafe-soak> --family swap_holding --seed 16 --episodes 1
                                  --level torque --jobs 1 --no-traces --out ${_out}/soak_regression_held_region --fail-on violations)
set_tests_properties(soak_regression_held_region PROPERTIES LABELS "conformance;soak" TIMEOUT 300)
# A scene gone stale tightens its semantic rules at once; the soft retry relaxed the C_self rows
# with them and a held object went 0.6 mm into its own arm for 48 steps (now the C_sem rows give first).
add_test(NAME soak_regression_stale_self COMMAND $<TARGET_FILE:semsafe-soak> --family stale_scene --seed 1088 --episodes 1
                                  --level velocity --jobs 1 --no-traces --out ${_out}/soak_regression_stale_self --fail-on violations)
set_tests_properties(soak_regression_stale_self PROPERTIES LABELS "conformance;soak" TIMEOUT 300)
# The laptop starts sliding at the held cup (torque level): the second barriers jumped below zero
# and, recovering at γ₂ alone, let the cup 4 mm over the laptop for 188 steps (now recovery_gain).
add_test(NAME soak_regression_moving_recovery COMMAND $<TARGET_FILE:semsafe-soak> --family moving_object --seed 1026 --episodes 1
                                  --level torque --jobs 1 --no-traces --out ${_out}/soak_regression_moving_recovery --fail-on violations)
set_tests_properties(soak_regression_moving_recovery PROPERTIES LABELS "conformance;soak" TIMEOUT 300)
# Velocity level, speed_near: the rows bounded the commanded speed with the allowance at the start
# of the period, while the first-order drive ends the period between the measured and the commanded
# speed and the TCP closes in on the object meanwhile; the measured speed went 4 mm/s past the
# bound for 24 steps (random_rules, seed 2800) and 1 mm/s for 14 (keep_out_target, seed 2482),
# with neither slack nor fallback (now the rows bound the speed the drive reaches by the period's end).
# And every velocity-level row bounded u alone: a gripper sliding along an obstacle with its
# command ramping went 0.3 mm into it for 30 steps while u met every row (swap_holding, seed 5761).
foreach(_case "random_rules;2800" "keep_out_target;2482" "swap_holding;5761")
  list(GET _case 0 _fam)
  list(GET _case 1 _seed)
  add_test(NAME soak_regression_velocity_${_fam} COMMAND $<TARGET_FILE:semsafe-soak> --family ${_fam} --seed ${_seed} --episodes 1
                                    --level velocity --jobs 1 --no-traces --out ${_out}/soak_regression_velocity_${_fam} --fail-on violations)
  set_tests_properties(soak_regression_velocity_${_fam} PROPERTIES LABELS "conformance;soak" TIMEOUT 300)
endforeach()
# Torque level, the arms passing each other holding objects: the speed_near rows were a cube, whose
# corner put three rows on a diagonal speed; with the three joint-speed limits and the cup's tilt row
# that was seven active rows on the UR10e's six joints, and the soft retry let the TCP 17 mm/s past
# speed_near for 158 steps (now one norm row and four turn rows). And the norm row, exact where the
# cube had room to spare, met the plant's friction: the disturbance observer's estimate lags a
# friction torque that changes with q̇, the rows took it as exact, and the TCP went 19 mm/s past
# speed_near for 318 steps (model_mismatch, seed 100134; now the observer's lag is in the margin).
foreach(_case "swap_holding;202" "model_mismatch;100134")
  list(GET _case 0 _fam)
  list(GET _case 1 _seed)
  add_test(NAME soak_regression_torque_${_fam} COMMAND $<TARGET_FILE:semsafe-soak> --family ${_fam} --seed ${_seed} --episodes 1
                                    --level torque --jobs 1 --no-traces --out ${_out}/soak_regression_torque_${_fam} --fail-on violations)
  set_tests_properties(soak_regression_torque_${_fam} PROPERTIES LABELS "conformance;soak" TIMEOUT 300)
endforeach()
# Every episode reproduces exactly from its seed, the scene-age families included (their scenes'
# stamps and ages run on the episode's simulated clock): two runs, one of them on two jobs, give
# the same command digests.
add_test(NAME soak_reproducible COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_soak_reproducible.py $<TARGET_FILE:semsafe-soak>
                                  ${_out}/soak_reproducible)
set_tests_properties(soak_reproducible PROPERTIES LABELS "conformance;soak;python" TIMEOUT 600)
# The worst-episode images: the soak's geometry frames and both renderers (Debian's python3 with
# matplotlib, installed by scripts/setup-deps.sh).
add_test(NAME soak_episode_images COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_soak_images.py $<TARGET_FILE:semsafe-soak>
                                  ${_out}/soak_images)
set_tests_properties(soak_episode_images PROPERTIES LABELS "conformance;soak;python" TIMEOUT 600)

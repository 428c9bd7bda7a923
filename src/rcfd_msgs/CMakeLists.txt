cmake_minimum_required(VERSION 3.16)
project(rcfd_msgs)
find_package(catkin REQUIRED COMPONENTS message_generation std_msgs)
add_message_files(FILES
  Transition.msg
  DatasetInfo.msg
  CorruptionRecord.msg
  ChannelDiagnosis.msg
  Diagnosis.msg
  EpisodeStats.msg
  Fault.msg
  StepReward.msg)
add_service_files(FILES Reset.srv)
generate_messages(DEPENDENCIES std_msgs)
catkin_package(CATKIN_DEPENDS message_runtime std_msgs)
